"""`hylos reproduce --quick`: the report renders, its numbers come from the run, runs repeat."""

import copy
import json
import re

import pytest

from hylos.cli.main import main
from hylos.report.claims import SECTIONS
from hylos.report.document import DIFFERS, NOT_IN_PAPER, REPRODUCED, Report
from hylos.report.reproduce import comparison_rows, reproduce


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce1")
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def second_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce2")
    reproduce(out, quick=True, progress_stream=None)
    return out


def table_lines(markdown: str) -> list[str]:
    """The rows of the sections' comparison tables (not their headers, not the verdict
    summary)."""
    lines, in_summary = [], False
    for line in markdown.splitlines():
        if line.startswith("## "):
            in_summary = line == "## Verdicts"
        elif line.startswith("| ") and not in_summary and not line.startswith("| quantity |"):
            lines.append(line)
    return lines


def test_every_figure_the_report_names_exists_and_is_not_empty(first_run):
    page = (first_run / "report.html").read_text()
    files = re.findall(r"data-file='([^']+)'", page)
    assert len(files) >= 13  # Fig. 8 and three figures for each of the four simulated cases
    for name in files:
        path = first_run / "figures" / name
        assert path.is_file() and path.stat().st_size > 1000, name
    for data in re.findall(r"src='data:image/png;base64,([^']*)'", page):
        assert len(data) > 1000
    md = (first_run / "report.md").read_text()
    for rel in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (first_run / rel).stat().st_size > 1000, rel


def test_every_number_in_the_table_was_computed_by_the_run(first_run):
    results = json.loads((first_run / "results.json").read_text())
    md = (first_run / "report.md").read_text()
    report = Report("t", results, comparison_rows(results))
    assert report.check_provenance() == []
    rendered = table_lines(report.to_markdown(first_run))
    assert rendered == table_lines(md)
    assert len(rendered) >= 20
    # the table follows the results: change one computed number and its row changes
    changed = copy.deepcopy(results)
    changed["sim_irregular"]["suboptimal"]["roll_error_max_deg"] += 1.0
    other = table_lines(Report("t", changed, comparison_rows(changed)).to_markdown(first_run))
    diff = [a for a, b in zip(rendered, other, strict=True) if a != b]
    assert len(diff) == 1 and "max roll error" in diff[0]


def test_verdicts_follow_the_numbers(first_run):
    """Every row has a verdict; the paper's sub-optimal rows have a rule, the optimal ones
    are ours; pushing the roll error after settling past the paper's 1 deg flips its verdict
    to 'differs' and the summary counts follow."""
    results = json.loads((first_run / "results.json").read_text())
    rows = comparison_rows(results)
    assert {c.section for c in rows} == set(SECTIONS)
    report = Report("t", results, rows)
    key = "sim_irregular.suboptimal.roll_error_max_after_settling_deg"
    row = next(c for c in rows if key in c.keys)
    assert row.verdict(results)[0] == (
        REPRODUCED if results["sim_irregular"]["suboptimal"][key.split(".")[-1]] < 1 else DIFFERS
    )
    for c in rows:
        if "optimal" in c.quantity and "sub-optimal" not in c.quantity:
            assert c.verdict(results)[0] == NOT_IN_PAPER, c.quantity
    before = report.verdict_counts("figs9_12")
    changed = copy.deepcopy(results)
    changed["sim_irregular"]["suboptimal"]["roll_error_max_after_settling_deg"] = 1.5
    after = Report("t", changed, comparison_rows(changed))
    assert next(c for c in after.comparisons if key in c.keys).verdict(changed)[0] == DIFFERS
    if row.verdict(results)[0] == REPRODUCED:
        counts = after.verdict_counts("figs9_12")
        assert counts[DIFFERS] == before[DIFFERS] + 1
        assert counts[REPRODUCED] == before[REPRODUCED] - 1
    # a value the run could not define is n/a, never a verdict
    changed["sim_irregular"]["suboptimal"]["roll_error_max_after_settling_deg"] = None
    assert next(c for c in rows if key in c.keys).verdict(changed)[0] == "n/a"


def test_report_has_sections_metadata_and_paper_figure_numbers(first_run):
    md = (first_run / "report.md").read_text()
    assert md.index("## Verdicts") < md.index("## Fig. 8")
    for title in SECTIONS.values():
        assert f"## {title}" in md
    for meta in ("git revision", "versions", "machine", "started (UTC)"):
        assert meta in md
    captions = re.findall(r"^\*(.+)\*$", md, flags=re.M)
    assert any(c.startswith("Fig. 8:") for c in captions)
    for number in ("Fig. 10", "Fig. 11", "Fig. 12", "Fig. 14", "Fig. 16"):
        assert any(c.startswith(number + ":") for c in captions), number
    assert not any("Figs. 9-12" in c for c in captions)  # each figure its own number
    assert "[7]" not in md and "eta_s" not in md


def test_the_paper_numbers_are_quoted_and_every_case_was_run(first_run):
    md = (first_run / "report.md").read_text()
    assert "| 16 / 42 |" in md and "| 0.6 / 0.15 |" in md and "| 10 / 30 |" in md
    results = json.loads((first_run / "results.json").read_text())
    assert results["meta"]["quick"] is True
    for case in ("sim_irregular", "exp_slopes", "exp_slopes_kinematic", "exp_irregular"):
        assert set(results[case]) >= {"none", "suboptimal", "optimal", "ratios"}
    # Fig. 8 shape, as the paper reports it
    f8 = results["fig8"]
    assert f8["nominal"]["stability"]["worst_heading_deg"] in (90.0, 270.0)
    assert f8["suboptimal_contains_nominal"] is True


def test_two_runs_give_the_same_table(first_run, second_run):
    a = table_lines((first_run / "report.md").read_text())
    b = table_lines((second_run / "report.md").read_text())
    assert a == b
