"""hylos sweep --ray: the 6-variant campaign on a local Ray cluster gives the pool's table.

One test (a local Ray instance takes ~10 s to start): the workers send their files back
(``ship``, the path a remote cluster takes), and the table equals the in-process one.
"""

from __future__ import annotations

import json

import pytest

from hylos.campaign import campaign_from_dict, run_campaign
from hylos.campaign.results import read_csv

pytest.importorskip("ray")

from test_campaign import numbers, six_variants  # noqa: E402


def test_local_ray_cluster_gives_the_same_table_as_six_single_runs(tmp_path):
    c = campaign_from_dict(six_variants())
    local = run_campaign(c, tmp_path / "local", workers=1)
    ray_run = run_campaign(c, tmp_path / "ray", workers=2, use_ray=True, ship=True)
    assert local.all_ok and ray_run.all_ok and ray_run.ran == 6
    assert numbers(read_csv(tmp_path / "ray" / "results.csv")) == numbers(
        read_csv(tmp_path / "local" / "results.csv")
    )
    for v in c.variants:  # the shipped files, with their paths on this machine
        folder = tmp_path / "ray" / "runs" / v.id
        assert (folder / "log.csv").read_bytes() == (
            tmp_path / "local" / "runs" / v.id / "log.csv"
        ).read_bytes()
        summary = json.loads((folder / "summary.json").read_text())
        assert all(str(folder) in p for p in summary["outputs"])
        assert json.loads((folder / "run.json").read_text())["status"] == "complete"
    again = run_campaign(c, tmp_path / "ray", workers=2, use_ray=True, ship=True)
    assert again.ran == 0
