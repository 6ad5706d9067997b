"""A small report builder: Markdown and one self-contained HTML page (figures inlined).

Numbers enter the report only through :class:`Comparison` rows whose ``ours`` values are
looked up by key in the run's results dictionary, so a test can check that every number in the
table was computed by the run (``Report.check_provenance``).
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from hylos.outputs import write_text


@dataclass(frozen=True)
class Comparison:
    """One row of the comparison table: the paper's value beside ours.

    ``keys`` are paths into the results dict ("sim_irregular.suboptimal.max_roll_error_deg"); the
    row's numbers are read from there when the table is rendered.
    """

    quantity: str
    paper: str
    keys: tuple[str, ...]
    fmt: str = ".3g"
    note: str = ""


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
    """Sections of text, figures and one comparison table, rendered to Markdown and HTML."""

    title: str
    results: dict
    comparisons: list[Comparison] = field(default_factory=list)
    blocks: list[tuple[str, str]] = field(default_factory=list)  # (kind, payload)

    def heading(self, text: str) -> None:
        self.blocks.append(("h2", text))

    def paragraph(self, text: str) -> None:
        self.blocks.append(("p", text))

    def figure(self, path: Path, caption: str) -> None:
        self.blocks.append(("figure", json.dumps({"path": str(path), "caption": caption})))

    def table_rows(self) -> list[list[str]]:
        rows = []
        for c in self.comparisons:
            ours = " / ".join(_format(lookup(self.results, k), c.fmt) for k in c.keys)
            rows.append([c.quantity, c.paper, ours, c.note])
        return rows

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
        return [Path(json.loads(p)["path"]) for kind, p in self.blocks if kind == "figure"]

    def to_markdown(self, relative_to: Path) -> str:
        out = [f"# {self.title}", ""]
        out += ["| quantity | paper | ours | note |", "| --- | --- | --- | --- |"]
        out += [
            "| " + " | ".join(cell.replace("|", "/") for cell in r) + " |"
            for r in self.table_rows()
        ]
        out.append("")
        for kind, payload in self.blocks:
            if kind == "h2":
                out += [f"## {payload}", ""]
            elif kind == "p":
                out += [payload, ""]
            else:
                f = json.loads(payload)
                rel = Path(f["path"]).resolve().relative_to(relative_to.resolve())
                out += [f"![{f['caption']}]({rel.as_posix()})", "", f"*{f['caption']}*", ""]
        return "\n".join(out)

    def to_html(self) -> str:
        esc = html.escape
        parts = [
            "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
            f"<title>{esc(self.title)}</title>",
            "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em}"
            "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:4px 8px;"
            "vertical-align:top}th{background:#eee}img{max-width:100%}figure{margin:1em 0}"
            "figcaption{font-style:italic}</style></head><body>",
            f"<h1>{esc(self.title)}</h1>",
            "<table><tr><th>quantity</th><th>paper</th><th>ours</th><th>note</th></tr>",
        ]
        for r in self.table_rows():
            parts.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>")
        parts.append("</table>")
        for kind, payload in self.blocks:
            if kind == "h2":
                parts.append(f"<h2>{esc(payload)}</h2>")
            elif kind == "p":
                parts.append(f"<p>{esc(payload)}</p>")
            else:
                f = json.loads(payload)
                data = base64.b64encode(Path(f["path"]).read_bytes()).decode()
                name = esc(Path(f["path"]).name)
                parts.append(
                    f"<figure><img alt='{esc(f['caption'])}' data-file='{name}'"
                    f" src='data:image/png;base64,{data}'>"
                    f"<figcaption>{esc(f['caption'])}</figcaption></figure>"
                )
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
