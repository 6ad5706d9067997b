"""The report's optional section comparing the controller's contact normals
(hylos reproduce --normals-modes): runs cut to 1 s."""

from __future__ import annotations

import pytest

from hylos.report import normals_modes as nm
from hylos.report.document import NOT_IN_PAPER, Report, Section


@pytest.fixture()
def short(monkeypatch):
    case = nm.CASES[0]
    monkeypatch.setattr(nm, "CASES", ((case[0], case[1], case[2], 1.0),))


def test_section_compares_the_three_modes_from_its_runs(tmp_path, short):
    labels = []
    results, timings = nm.run_normals_modes(tmp_path, quick=True, step=labels.append)
    assert len(labels) == 3 and len(timings) == 3
    runs = results["sim_irregular"]
    assert {runs[k]["normals"] for k in ("known", "average_plane", "estimated")} == {
        "known",
        "average-plane",
        "estimated",
    }
    for key in ("known", "average_plane", "estimated"):
        r = runs[key]
        assert r["simulated_time_s"] == pytest.approx(1.0)
        # the split parts are each at most the whole angle (a right-angle decomposition)
        assert r["normal_error_sideways_mean_deg"] <= r["normal_error_mean_deg"] + 1e-9
        assert r["normal_error_in_plane_mean_deg"] <= r["normal_error_mean_deg"] + 1e-9
    # the oracle's error is only the gap between the terrain below the wheel centre and
    # MuJoCo's contact normal; the average plane's is larger on this terrain
    assert runs["known"]["normal_error_mean_deg"] < runs["average_plane"]["normal_error_mean_deg"]
    report = Report("t", {nm.SECTION_KEY: results}, comparisons=nm.comparison_rows())
    report.sections.append(Section(nm.SECTION_TITLE, nm.SECTION_KEY, notes=nm.notes({})))
    assert report.check_provenance() == []
    assert report.verdict_counts(nm.SECTION_KEY)[NOT_IN_PAPER] == len(report.comparisons)
    text = report.to_markdown(tmp_path)
    assert nm.SECTION_TITLE in text and "average plane" in text
    for name in nm.output_names():
        assert (tmp_path / name).is_file(), name


def test_reproduce_with_normals_modes_adds_the_section(tmp_path, short):
    from hylos.report.reproduce import output_names, reproduce

    results = reproduce(
        tmp_path, quick=True, progress_stream=None, cases=(), controllers=(), normals_modes=True
    )
    assert set(results[nm.SECTION_KEY]["sim_irregular"]) >= {"known", "estimated"}
    assert f"## {nm.SECTION_TITLE}" in (tmp_path / "report.md").read_text()
    names = output_names(cases=(), controllers=(), normals_modes=True)
    assert all((tmp_path / n).is_file() for n in names), names


def test_reproduce_help_names_the_flag(capsys):
    from hylos.cli.main import main

    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    assert "--normals-modes" in capsys.readouterr().out
