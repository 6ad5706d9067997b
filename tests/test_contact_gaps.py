"""``contact_gaps`` (what a placement's least-squares fit asks for, seven times an iteration)
gives exactly the ``gap`` of ``contact_geometry`` on every terrain kind and both contact models,
and refuses a wheel lying flat as it does."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import random_pose, random_q
from hylos.errors import SingularConfigurationError
from hylos.kinetostatics.contact import contact_gaps, contact_geometry
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.terrain import PlaneTerrain
from hylos.terrain.profile import two_slopes


@pytest.mark.parametrize("model", ["exact", "paper"])
@pytest.mark.parametrize(
    "terrain", [PlaneTerrain(0.3, 1.0), two_slopes()], ids=["plane", "profile"]
)
def test_contact_gaps_are_contact_geometrys_own(model, terrain):
    v = HylosClosedForm()
    rng = np.random.default_rng(4)
    q = random_q(v, rng, 16)
    pos, R = random_pose(rng, 16)
    chain = v.chain(q)
    full = contact_geometry(pos, R, chain, v.wheel_radius, terrain, model)
    gaps = contact_gaps(pos, R, chain, v.wheel_radius, terrain, model)
    assert np.array_equal(gaps, full.gap)  # bit for bit: the same operations
    assert np.ptp(gaps) > 1e-3  # not a trivial case


def test_contact_gaps_refuse_a_wheel_lying_flat():
    v = HylosClosedForm()
    chain = v.chain(v.q_nominal)
    # turn the platform so that the wheel axes (platform y) point along the world's z
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    for fn in (contact_geometry, contact_gaps):
        with pytest.raises(SingularConfigurationError):
            fn(np.zeros(3), R, chain, v.wheel_radius, PlaneTerrain(0.0))
