"""Public API functions refuse non-finite weights and wheelbases (issue 12, item 6)."""

import math

import numpy as np
import pytest

import hylos
from hylos.criteria.objective import objective
from hylos.errors import InvalidParameterError
from hylos.posture.suboptimal import suboptimal_posture


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, "1", None, True])
@pytest.mark.parametrize("which", ["k_s", "k_rho"])
def test_objective_refuses_bad_weights(which, bad):
    with pytest.raises(InvalidParameterError, match=which):
        objective([0.3, 0.3, 0.3, 0.3], [0.2, 0.2, 0.2, 0.2], **{which: bad})


def test_objective_weights_zero_are_allowed():
    assert objective([0.5] * 4, [0.5] * 4, k_s=0.0, k_rho=1.0) == pytest.approx(1.0)


@pytest.mark.parametrize("which", ["k_s", "k_rho"])
def test_evaluate_with_nan_weight_raises_instead_of_nan_phi(which):
    vehicle = hylos.HylosClosedForm()
    q, pose, terrain = hylos.nominal_on_slope(vehicle, math.radians(10), 0.0)
    ok = hylos.evaluate(vehicle, q, pose.position, pose.rotation, terrain)
    assert np.isfinite(ok.phi)
    with pytest.raises(InvalidParameterError, match=which):
        hylos.evaluate(vehicle, q, pose.position, pose.rotation, terrain, **{which: math.nan})


@pytest.mark.parametrize(
    "x_nominal",
    [[0.3, math.nan, -0.3, -0.3], [0.3, math.inf, -0.3, -0.3], [], [[0.3, 0.3]], "abc"],
)
def test_suboptimal_posture_refuses_bad_wheelbases(x_nominal):
    with pytest.raises(InvalidParameterError, match="x_nominal"):
        suboptimal_posture(x_nominal, -0.25, 0.0)


@pytest.mark.parametrize("z_g,pitch", [(math.nan, 0.0), (-0.25, math.nan), ("low", 0.0)])
def test_suboptimal_posture_refuses_bad_scalars(z_g, pitch):
    with pytest.raises(InvalidParameterError):
        suboptimal_posture([0.3, 0.3, -0.3, -0.3], z_g, pitch)


def test_suboptimal_posture_finite_for_good_input():
    p = suboptimal_posture([0.3, 0.3, -0.3, -0.3], -0.25, math.radians(10))
    assert np.all(np.isfinite(p))
