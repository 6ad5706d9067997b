"""MkDocs hook: the equations become MathML at build time, so the site shows them without a
network (browsers render MathML natively; no MathJax download from a CDN).

``pymdownx.arithmatex`` (generic mode) wraps inline TeX as ``<span class="arithmatex">\\(...\\)
</span>`` and display TeX as ``<div class="arithmatex">\\[...\\]</div>``; each is replaced by
latex2mathml's ``<math>``. An equation it cannot convert is a build warning (so
``mkdocs build --strict`` fails on it) and stays as TeX.
"""

from __future__ import annotations

import html
import logging
import re

from latex2mathml.converter import convert

log = logging.getLogger("mkdocs.hooks.math_offline")

_INLINE = re.compile(r'<span class="arithmatex">\\\((.+?)\\\)</span>', re.S)
_DISPLAY = re.compile(r'<div class="arithmatex">\\\[(.+?)\\\]</div>', re.S)


def _mathml(tex: str, display: bool, page) -> str | None:
    try:
        return convert(html.unescape(tex).strip(), display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises plain exceptions on unknown commands
        log.warning("%s: equation %r not converted to MathML: %s", page.file.src_uri, tex, exc)
        return None


def on_page_content(content, page, config, files):
    def inline(m):
        out = _mathml(m.group(1), False, page)
        return m.group(0) if out is None else f'<span class="arithmatex">{out}</span>'

    def display(m):
        out = _mathml(m.group(1), True, page)
        return m.group(0) if out is None else f'<div class="arithmatex">{out}</div>'

    return _INLINE.sub(inline, _DISPLAY.sub(display, content))
