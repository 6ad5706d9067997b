"""The docs' equations are turned into MathML at build time (docs/hooks/math_offline.py)."""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path
from types import SimpleNamespace

import pytest

pytest.importorskip("latex2mathml")

HOOK = Path(__file__).resolve().parents[1] / "docs" / "hooks" / "math_offline.py"
PAGE = SimpleNamespace(file=SimpleNamespace(src_uri="concepts.md"))


def _hook():
    spec = importlib.util.spec_from_file_location("math_offline", HOOK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_inline_and_display_tex_become_mathml():
    html = (
        '<p>margin <span class="arithmatex">\\(m_s = \\min_i \\theta_i\\)</span> and</p>'
        '<div class="arithmatex">\\[\\mathbf{f} = (\\mathbf{L}^t)^+ \\mathbf{w}_t\\]</div>'
    )
    out = _hook().on_page_content(html, PAGE, None, None)
    assert out.count("<math") == 2
    assert 'display="inline"' in out and 'display="block"' in out
    assert "\\(" not in out and "\\[" not in out
    assert "<mi>&#x003B8;</mi>" in out  # \theta is a MathML identifier (θ), not TeX text


def test_an_equation_it_cannot_convert_is_a_warning_and_stays_tex(caplog):
    html = '<span class="arithmatex">\\(\\frac{1}{\\)</span>'
    with caplog.at_level(logging.WARNING, logger="mkdocs.hooks.math_offline"):
        out = _hook().on_page_content(html, PAGE, None, None)
    assert out == html
    assert any("concepts.md" in r.getMessage() for r in caplog.records)
