"""A small report builder: Markdown and one self-contained HTML page (figures inlined).

Numbers enter the report only through :class:`Comparison` rows whose ``ours`` values are
looked up by key in the run's results dictionary, so a test can check that every number in the
table was computed by the run (``Report.check_provenance``). Each row carries its verdict rule
(``check``): the verdict is computed from the same values, never typed in. Rows are grouped by
``section`` (one per paper figure); the report opens with the verdict counts per section and
the run's metadata, then each section's own table, its reading notes and its figures.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hylos.outputs import write_text

REPRODUCED = "reproduced"
DIFFERS = "differs"
NOT_IN_PAPER = "not in the paper"
NOT_AVAILABLE = "n/a"
VERDICTS = (REPRODUCED, DIFFERS, NOT_IN_PAPER, NOT_AVAILABLE)


@dataclass(frozen=True)
class Comparison:
    """One row of a comparison table: the paper's value beside ours, and the verdict.

    ``keys`` are paths into the results dict ("sim_irregular.suboptimal.max_roll_error_deg"); the
    row's numbers are read from there when the table is rendered. ``check`` (the values, in the
    order of ``keys`` -> True when the paper's claim holds) gives the verdict "reproduced", or
    "differs — ``why``"; without a check the row is "not in the paper" (our own addition, e.g.
    the on-line optimal control the paper did not run). A row whose values are not all defined
    is "n/a". ``section`` names the paper figure(s) the row belongs to.
    """

    quantity: str
    paper: str
    keys: tuple[str, ...]
    fmt: str = ".3g"
    note: str = ""
    check: Callable[..., bool] | None = None
    why: str = ""
    section: str = ""

    def values(self, results: dict) -> list[object]:
        return [lookup(results, k) for k in self.keys]

    def verdict(self, results: dict) -> tuple[str, str]:
        """(verdict, text): one of :data:`VERDICTS`, and the text shown in the table."""
        if self.check is None:
            return NOT_IN_PAPER, NOT_IN_PAPER
        values = self.values(results)
        if any(v is None or (isinstance(v, float) and not math.isfinite(v)) for v in values):
            return NOT_AVAILABLE, "n/a (not computed)"
        if self.check(*values):
            return REPRODUCED, REPRODUCED
        return DIFFERS, f"{DIFFERS} — {self.why}" if self.why else DIFFERS


@dataclass
class Section:
    """One part of the report: a heading, its comparison rows' section name, reading notes
    (paragraphs) and figures (path, caption)."""

    title: str
    key: str
    notes: list[str] = field(default_factory=list)
    figures: list[tuple[Path, str]] = field(default_factory=list)


TABLE_HEADER = ["quantity", "paper", "ours", "verdict", "note"]


def lookup(results: dict, key: str) -> object:
    node: object = results
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"results have no {key!r} (missing {part!r})")
        node = node[part]
    return node


def _format(value: object, fmt: str) -> str:
    if value is None:  # JSON null: a number that is not defined (e.g. a ratio over zero)
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "n/a"
        return format(value, fmt)
    return str(value)


@dataclass
class Report:
    """A verdict summary, run metadata, then sections (each with its own comparison table,
    notes and figures), rendered to Markdown and HTML. ``blocks`` are free paragraphs and
    figures placed after the summary (kept for callers that build a report by hand)."""

    title: str
    results: dict
    comparisons: list[Comparison] = field(default_factory=list)
    blocks: list[tuple[str, str]] = field(default_factory=list)  # (kind, payload)
    sections: list[Section] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)
    intro: list[str] = field(default_factory=list)

    def heading(self, text: str) -> None:
        self.blocks.append(("h2", text))

    def paragraph(self, text: str) -> None:
        self.blocks.append(("p", text))

    def figure(self, path: Path, caption: str) -> None:
        self.blocks.append(("figure", json.dumps({"path": str(path), "caption": caption})))

    def table_rows(self, section: str | None = None) -> list[list[str]]:
        """[quantity, paper, ours, verdict, note] of every row (of ``section`` when given)."""
        rows = []
        for c in self.comparisons:
            if section is not None and c.section != section:
                continue
            ours = " / ".join(_format(v, c.fmt) for v in c.values(self.results))
            rows.append([c.quantity, c.paper, ours, c.verdict(self.results)[1], c.note])
        return rows

    def verdict_counts(self, section: str | None = None) -> dict[str, int]:
        """How many rows (of ``section``) have each verdict."""
        counts = dict.fromkeys(VERDICTS, 0)
        for c in self.comparisons:
            if section is None or c.section == section:
                counts[c.verdict(self.results)[0]] += 1
        return counts

    def _table_sections(self) -> list[tuple[str, str]]:
        """(section key, title) in order: the sections, then rows of no listed section."""
        keys = [(s.key, s.title) for s in self.sections]
        known = {k for k, _ in keys}
        rest = [c.section for c in self.comparisons if c.section not in known]
        return keys + [(k, k or "Comparison") for k in dict.fromkeys(rest)]

    def summary_rows(self) -> list[list[str]]:
        """[section, reproduced, differs, not in the paper, n/a] per section with rows."""
        rows = []
        for key, title in self._table_sections():
            n = self.verdict_counts(key)
            if sum(n.values()):
                rows.append([title, *(str(n[v]) for v in VERDICTS)])
        return rows

    def _differing(self, section: str) -> list[str]:
        return [
            c.quantity
            for c in self.comparisons
            if c.section == section and c.verdict(self.results)[0] == DIFFERS
        ]

    def check_provenance(self) -> list[str]:
        """Keys of the comparison table that the results do not hold (empty when all do)."""
        missing = []
        for c in self.comparisons:
            for k in c.keys:
                try:
                    lookup(self.results, k)
                except KeyError:
                    missing.append(k)
        return missing

    def figures(self) -> list[Path]:
        own = [Path(p) for s in self.sections for p, _ in s.figures]
        return own + [Path(json.loads(p)["path"]) for kind, p in self.blocks if kind == "figure"]

    def to_markdown(self, relative_to: Path) -> str:
        def table(header: list[str], rows: list[list[str]]) -> list[str]:
            lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
            lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
            return lines + [""]

        def fig(path: Path, caption: str) -> list[str]:
            rel = Path(path).resolve().relative_to(relative_to.resolve())
            return [f"![{caption}]({rel.as_posix()})", "", f"*{caption}*", ""]

        out = [f"# {self.title}", ""]
        out += [p + "\n" for p in self.intro]
        out += ["## Verdicts", ""]
        out += table(["section", *VERDICTS], self.summary_rows())
        if self.metadata:
            out += ["Run: " + "; ".join(f"{k}: {v}" for k, v in self.metadata.items()), ""]
        for key, title in self._table_sections():
            section = next((s for s in self.sections if s.key == key), None)
            out += [f"## {title}", ""]
            rows = self.table_rows(key)
            if rows:
                out += table(TABLE_HEADER, rows)
            for note in section.notes if section else ():
                out += [note, ""]
            for path, caption in section.figures if section else ():
                out += fig(path, caption)
        for kind, payload in self.blocks:
            if kind == "h2":
                out += [f"## {payload}", ""]
            elif kind == "p":
                out += [payload, ""]
            else:
                f = json.loads(payload)
                out += fig(Path(f["path"]), f["caption"])
        return "\n".join(out)

    def to_html(self) -> str:
        esc = html.escape
        parts = [
            "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
            f"<title>{esc(self.title)}</title>",
            "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em}"
            "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:4px 8px;"
            "vertical-align:top}th{background:#eee}img{max-width:100%}figure{margin:1em 0}"
            "figcaption{font-style:italic}.v-reproduced{background:#e3f4e3}"
            ".v-differs{background:#fbeede}dl.meta{display:grid;grid-template-columns:max-content"
            " auto;gap:2px 12px}dt{font-weight:bold}dd{margin:0}</style></head><body>",
            f"<h1>{esc(self.title)}</h1>",
        ]

        def table(header: list[str], rows: list[list[str]], verdict_col: int | None) -> None:
            parts.append("<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>")
            for r in rows:
                cells = []
                for i, c in enumerate(r):
                    cls = ""
                    if i == verdict_col:
                        cls = f" class='v-{c.split(' ')[0].replace('/', '')}'"
                    cells.append(f"<td{cls}>{esc(c)}</td>")
                parts.append("<tr>" + "".join(cells) + "</tr>")
            parts.append("</table>")

        def fig(path: Path, caption: str) -> None:
            data = base64.b64encode(Path(path).read_bytes()).decode()
            name = esc(Path(path).name)
            parts.append(
                f"<figure><img alt='{esc(caption)}' data-file='{name}'"
                f" src='data:image/png;base64,{data}'>"
                f"<figcaption>{esc(caption)}</figcaption></figure>"
            )

        parts += [f"<p>{esc(p)}</p>" for p in self.intro]
        parts.append("<h2>Verdicts</h2>")
        table(["section", *VERDICTS], self.summary_rows(), None)
        if self.metadata:
            parts.append("<h3>Run</h3><dl class='meta'>")
            parts += [f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in self.metadata.items()]
            parts.append("</dl>")
        for key, title in self._table_sections():
            section = next((s for s in self.sections if s.key == key), None)
            parts.append(f"<h2 id='{esc(key)}'>{esc(title)}</h2>")
            rows = self.table_rows(key)
            if rows:
                table(TABLE_HEADER, rows, 3)
            for note in section.notes if section else ():
                parts.append(f"<p>{esc(note)}</p>")
            for path, caption in section.figures if section else ():
                fig(path, caption)
        for kind, payload in self.blocks:
            if kind == "h2":
                parts.append(f"<h2>{esc(payload)}</h2>")
            elif kind == "p":
                parts.append(f"<p>{esc(payload)}</p>")
            else:
                f = json.loads(payload)
                fig(Path(f["path"]), f["caption"])
        parts.append("</body></html>")
        return "\n".join(parts)

    def write(self, folder: Path) -> tuple[Path, Path]:
        """Write report.md and report.html into ``folder``; returns both paths.

        Each is written under a temporary name and renamed when complete (hylos.outputs).
        """
        folder.mkdir(parents=True, exist_ok=True)
        md = write_text(folder / "report.md", self.to_markdown(folder))
        page = write_text(folder / "report.html", self.to_html())
        return md, page
