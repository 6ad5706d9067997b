import importlib

import pytest

PACKAGES = [
    "hylos",
    "hylos.geometry",
    "hylos.terrain",
    "hylos.kinetostatics",
    "hylos.criteria",
    "hylos.posture",
    "hylos.control",
    "hylos.sim",
    "hylos.model",
    "hylos.report",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_name_in_all_resolves(name):
    mod = importlib.import_module(name)
    assert mod.__all__, f"{name} exports nothing"
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names missing attributes: {missing}"
    assert len(set(mod.__all__)) == len(mod.__all__)


def test_version_matches_package_metadata():
    from importlib.metadata import version

    import hylos

    assert hylos.__version__ == version("hylos")


def test_records_and_vehicles_hand_out_read_only_arrays():
    import math

    import numpy as np

    from hylos import HylosClosedForm, analyze, nominal_on_slope

    v = HylosClosedForm()
    q, pose, terrain = nominal_on_slope(v, math.radians(10), 0.3)
    q[:, 0] = 0.2  # the caller's copy is theirs to change ...
    assert np.all(v.q_nominal[:, 0] == 0.0)  # ... the vehicle's nominal posture is not touched
    for arr in (v.q_nominal, v.q_lower, v.q_upper, v.qdot_max, v.wheel_radius):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0
    r = analyze(v, v.q_nominal, pose, terrain)
    e = r.evaluation
    for arr in (
        e.forces,
        e.theta,
        e.L,
        e.J,
        e.contact.r,
        e.contact.point_world,
        r.q,
        pose.position,
        v.chain(v.q_nominal).wheel_center,
    ):
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0.0
