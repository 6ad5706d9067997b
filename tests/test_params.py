import math

import pytest

from hylos.errors import InvalidParameterError, ModelFileError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams, load_params


def test_builtin_defaults_are_the_design_values():
    p = load_params()
    assert p == HylosParams()
    assert p.mass == pytest.approx(12.0)
    assert 2 * p.x_nominal == pytest.approx(0.60)  # wheelbase of the paper's ~60 cm robot
    assert p.alpha_max == pytest.approx(math.radians(50))
    assert p.beta_min == pytest.approx(math.radians(-140))


def test_user_file_overrides_and_feeds_the_kinematics(tmp_path):
    f = tmp_path / "big.toml"
    f.write_text('name = "big"\n[geometry]\nl_1 = 0.3\n[mass]\nplatform = 10.0\n')
    p = load_params(f)
    assert p.l_1 == 0.3 and p.m_platform == 10.0 and p.l_2 == 0.2
    v = HylosClosedForm(p)
    assert v.name == "big"
    assert v.chain(v.q_nominal).wheel_center[0, 0] == pytest.approx(p.l_x + 0.3)


@pytest.mark.parametrize(
    "text,match",
    [
        ("[geometry\nl_1 = 1", "not valid TOML"),
        ("[geometry]\nl_9 = 1.0\n", "unknown key 'l_9'"),
        ("[wheels]\nr = 1.0\n", r"unknown section \[wheels\]"),
        ("[geometry]\nr_w = -0.05\n", "r_w = -0.05: must be > 0"),
        ("[mass]\nplatform = -1.0\n", "m_platform = -1.0: must be > 0"),
        ("[ground]\nfriction = -0.2\n", "friction = -0.2: must be >= 0"),
        ('[geometry]\nl_1 = "long"\n', "must be a number"),
        ("[limits]\nalpha = [10.0]\n", r"\[min_deg, max_deg\]"),
        ("[limits]\nalpha = [50.0, -50.0]\n", "alpha_min must be below alpha_max"),
    ],
)
def test_bad_parameter_files_name_the_problem(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ModelFileError, match=match):
        load_params(f)


def test_missing_file_and_direct_bad_values():
    with pytest.raises(ModelFileError, match="does not exist"):
        load_params("no/such/file.toml")
    with pytest.raises(InvalidParameterError, match="finite"):
        HylosParams(l_x=float("nan"))
