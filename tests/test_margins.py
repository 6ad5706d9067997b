"""Static and energy stability margins (hylos.criteria.margins) against hand-computed vectors."""

import math

import numpy as np
import pytest

from hylos.criteria import (
    STABILITY_METHODS,
    axis_margins,
    energy_heights,
    energy_margins,
    margin_unit,
    static_margins,
    tipover_angles,
)
from hylos.errors import InvalidParameterError

# A rectangle 2a x 2b on the plane z = 0: FL (a, b), FR (a, -b), RL (-a, b), RR (-a, -b).
A, B = 0.4, 0.3
RECT = np.array([[A, B, 0.0], [A, -B, 0.0], [-A, B, 0.0], [-A, -B, 0.0]])
CYCLE = (0, 2, 3, 1)  # FL -> RL -> RR -> FR: axes left (y = b), rear (x = -a), right, front
MASS, G = 2.0, 9.81
WEIGHT = np.array([0.0, 0.0, -MASS * G])


def test_rectangle_on_flat_ground_by_hand():
    """COM at (0.1, -0.05, 0.25), gravity along -z.

    Static: the distance from (0.1, -0.05) to each edge line: left b - y = 0.35, rear
    a + x = 0.5, right b + y = 0.25, front a - x = 0.3.
    Energy: every axis is horizontal (psi = 0); the COM lies |r| = sqrt(d^2 + h^2) from the
    axis, h = 0.25 above it, and rises to |r| above the axis at the tipping point:
    h_i = sqrt(d_i^2 + 0.25^2) - 0.25, E_i = m g h_i with m g = 19.62 N.
    """
    com = [0.1, -0.05, 0.25]
    d = np.array([0.35, 0.5, 0.25, 0.3])
    rise = np.sqrt(d**2 + 0.25**2) - 0.25
    np.testing.assert_allclose(static_margins(RECT, com, WEIGHT, CYCLE), d, atol=1e-12)
    np.testing.assert_allclose(energy_heights(RECT, com, WEIGHT, CYCLE), rise, atol=1e-12)
    np.testing.assert_allclose(energy_margins(RECT, com, WEIGHT, CYCLE), 19.62 * rise, atol=1e-10)
    # the right axis (d = 0.25 = h) is the lowest: 0.25 (sqrt 2 - 1) m
    assert np.min(energy_heights(RECT, com, WEIGHT, CYCLE)) == pytest.approx(
        0.25 * (math.sqrt(2) - 1), abs=1e-12
    )


@pytest.mark.parametrize("eta_deg", [20.0, 60.0])
def test_tilted_rectangle_by_hand(eta_deg):
    """The same rectangle on a slope descending towards its front: in the vehicle's frame the
    weight is m g (sin eta, 0, -cos eta), up = (-sin eta, 0, cos eta); COM (0, 0, h), h = 0.25.

    Front axis (x = a, along +y, horizontal): the horizontal direction into the polygon is
    (-cos eta, 0, -sin eta), so d = a cos eta - h sin eta; r = (-a, 0, h) from the axis,
    r . up = a sin eta + h cos eta, rise = sqrt(a^2 + h^2) - a sin eta - h cos eta.
    Rear axis: d = a cos eta + h sin eta, rise = sqrt(a^2 + h^2) + a sin eta - h cos eta.
    Side axes (along x, inclined by psi = eta): d = b, rise = cos(eta) (sqrt(b^2 + h^2) - h).
    At 60 deg, tan(eta) = 1.73 > a / h = 1.6: the COM is beyond the front axis, d < 0, and the
    energy margins take the negative sign.
    """
    eta, h = math.radians(eta_deg), 0.25
    c, s = math.cos(eta), math.sin(eta)
    weight = MASS * G * np.array([s, 0.0, -c])
    com = [0.0, 0.0, h]
    rr = math.hypot(A, h)
    d_front, d_rear = A * c - h * s, A * c + h * s
    rise_front = rr - A * s - h * c
    rise_rear = rr + A * s - h * c
    rise_side = c * (math.hypot(B, h) - h)
    d = np.array([B, d_rear, B, d_front])  # left, rear, right, front
    rise = np.array([rise_side, rise_rear, rise_side, math.copysign(rise_front, d_front)])
    np.testing.assert_allclose(static_margins(RECT, com, weight, CYCLE), d, atol=1e-12)
    np.testing.assert_allclose(energy_heights(RECT, com, weight, CYCLE), rise, atol=1e-12)
    np.testing.assert_allclose(
        energy_margins(RECT, com, weight, CYCLE), MASS * G * rise, atol=1e-10
    )
    if eta_deg == 60.0:
        assert d_front < 0 and np.min(energy_heights(RECT, com, weight, CYCLE)) < 0


def _brute_force_rise(p0, p1, com, up):
    """Rotate the COM about the axis p0 -> p1 on a fine grid; the highest point minus now."""
    a = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = com - p0
    along = np.dot(rel, a) * a
    r = rel - along
    b = np.cross(a, r)
    phi = np.linspace(-math.pi, math.pi, 200_001)
    pts = along[None] + np.cos(phi)[:, None] * r[None] + np.sin(phi)[:, None] * b[None]
    return float(np.max(pts @ up) - rel @ up)


def test_energy_rise_equals_a_brute_force_rotation_on_random_quadrilaterals():
    rng = np.random.default_rng(7)
    for _ in range(20):
        pts = RECT + rng.uniform(-0.1, 0.1, size=(4, 3))
        com = np.array([*rng.uniform(-0.15, 0.15, 2), rng.uniform(0.1, 0.5)])
        tilt = rng.uniform(-0.5, 0.5, 2)
        up = np.array([math.sin(tilt[0]), math.sin(tilt[1]), 1.0])
        up /= np.linalg.norm(up)
        rise = energy_heights(pts, com, -up * 5.0, CYCLE)
        d = static_margins(pts, com, -up * 5.0, CYCLE)
        idx = np.array(CYCLE)
        for k in range(4):
            p0, p1 = pts[idx[k]], pts[idx[(k + 1) % 4]]
            expected = _brute_force_rise(p0, p1, com, up)
            assert abs(rise[k]) == pytest.approx(expected, abs=1e-9)
            assert np.sign(rise[k]) == np.sign(d[k]) or expected < 1e-12


def test_all_margins_change_sign_where_the_force_angle_does():
    rng = np.random.default_rng(3)
    for _ in range(50):
        com = np.array([*rng.uniform(-0.8, 0.8, 2), rng.uniform(0.05, 0.6)])
        f = np.array([*rng.uniform(-3, 3, 2), -10.0])
        theta = tipover_angles(RECT, com, f, CYCLE)
        for method in ("static", "energy", "energy-normalised"):
            m = axis_margins(method, RECT, com, f, CYCLE)
            np.testing.assert_array_equal(m > 0, theta > 0)


def test_batch_axes_and_units():
    com = np.array([[0.0, 0.0, 0.25], [0.1, -0.05, 0.25]])
    pts = np.broadcast_to(RECT, (2, 4, 3))
    w = np.broadcast_to(WEIGHT, (2, 3))
    out = static_margins(pts, com, w, CYCLE)
    assert out.shape == (2, 4)
    np.testing.assert_allclose(out[0], [B, A, B, A])
    assert [margin_unit(m) for m in STABILITY_METHODS] == ["rad", "rad", "m", "J", "m"]


def test_refusals():
    with pytest.raises(InvalidParameterError, match="gravity"):
        static_margins(RECT, [0, 0, 0.25], [0.0, 0.0, 0.0], CYCLE)
    with pytest.raises(InvalidParameterError, match="coincide"):
        static_margins(np.zeros((4, 3)), [0, 0, 0.25], WEIGHT, CYCLE)
    with pytest.raises(InvalidParameterError, match="not a tip-over angle"):
        tipover_angles(RECT, [0, 0, 0.25], WEIGHT, CYCLE, method="static")
    with pytest.raises(InvalidParameterError, match="unknown"):
        margin_unit("bogus")
    with pytest.raises(InvalidParameterError, match="unknown"):
        axis_margins("force-angle", RECT, [0, 0, 0.25], WEIGHT, CYCLE)


def _hylos_analysis(slope_deg, heading_deg, method):
    import hylos

    vehicle = hylos.HylosClosedForm()
    q, pose, terrain = hylos.nominal_on_slope(
        vehicle, math.radians(slope_deg), math.radians(heading_deg)
    )
    return hylos.analyze(
        vehicle, q, pose, terrain, stability_method=method, lump_mass=True
    ).to_dict()


def test_hylos_nominal_posture_by_hand():
    """The rigid nominal posture (alpha = 0, beta = -90 deg) puts the contacts at
    (+-(l_x + l_1), +-l_y) = (+-0.30, +-0.15) m, r_w + l_2 = 0.25 m below G, and with the
    mass lumped at G (12 kg) on flat ground: static margins 0.15 m (sides) and 0.30 m
    (front, rear); rises sqrt(0.15^2 + 0.25^2) - 0.25 and sqrt(0.30^2 + 0.25^2) - 0.25.
    On a 20 deg side slope (left side up, heading 90 deg) the downhill side RR-FR keeps
    d = 0.15 cos 20 - 0.25 sin 20 (the tilted-rectangle case above)."""
    d = _hylos_analysis(0.0, 0.0, "static")
    by_axis = {a["axis"]: a["margin_m"] for a in d["tipover_axes"]}
    assert by_axis == pytest.approx({"FL-RL": 0.15, "RL-RR": 0.30, "RR-FR": 0.15, "FR-FL": 0.30})
    assert d["stability_margin_m"] == pytest.approx(0.15)
    assert d["stability_margin_rad"] == pytest.approx(math.atan(0.15 / 0.25))  # still there
    e = _hylos_analysis(0.0, 0.0, "energy")
    assert e["stability_margin_J"] == pytest.approx(12 * 9.81 * (math.hypot(0.15, 0.25) - 0.25))
    n = _hylos_analysis(0.0, 0.0, "energy-normalised")
    rises = {a["axis"]: a["margin_normalised_m"] for a in n["tipover_axes"]}
    assert rises["RL-RR"] == pytest.approx(math.hypot(0.30, 0.25) - 0.25)
    side = _hylos_analysis(20.0, 90.0, "static")
    eta = math.radians(20.0)
    assert side["stability_margin_m"] == pytest.approx(
        0.15 * math.cos(eta) - 0.25 * math.sin(eta), abs=1e-9
    )
    assert {a["axis"]: a["margin_m"] for a in side["tipover_axes"]}["FL-RL"] == pytest.approx(
        0.15 * math.cos(eta) + 0.25 * math.sin(eta), abs=1e-9
    )


def test_static_and_energy_margins_refuse_an_external_wrench():
    import hylos

    vehicle = hylos.HylosClosedForm()
    q, pose, terrain = hylos.nominal_on_slope(vehicle, 0.1, 0.0)
    with pytest.raises(InvalidParameterError, match="gravity alone"):
        hylos.evaluate(
            vehicle, q, pose.position, pose.rotation, terrain,
            stability_method="energy", external_force=[1.0, 0.0, 0.0],
        )  # fmt: skip
    with pytest.raises(InvalidParameterError, match="unknown"):
        hylos.evaluate(vehicle, q, pose.position, pose.rotation, terrain, stability_method="x")


def test_cli_analyze_stability_flag(capsys):
    import json

    from hylos.cli.main import main

    for method, key, unit in (
        ("static", "stability_margin_m", "m"),
        ("energy", "stability_margin_J", "J"),
        ("energy-normalised", "stability_margin_normalised_m", "m"),
    ):
        assert main(["analyze", "--slope", "20", "--heading", "90", "--json",
                     "--stability", method]) == 0  # fmt: skip
        d = json.loads(capsys.readouterr().out)
        assert d["stability_method"] == method and d[key] > 0
        per_axis = key.replace("stability_margin", "margin")
        assert d[key] == pytest.approx(min(a[per_axis] for a in d["tipover_axes"]))
        assert main(["analyze", "--slope", "20", "--heading", "90", "--stability", method]) == 0
        out = capsys.readouterr().out
        assert f"margin [{unit}]" in out and f"= {d[key]:.4f} {unit} (lowest axis)" in out


def test_slope_map_and_optimize_with_a_static_margin(capsys, tmp_path):
    """The stability limit (margin > 0) is the same with the static margin as with the
    force-angle one (both change sign together); the grid's margin is in metres. optimize
    keeps Phi with the force-angle theta_i and reports the static margin beside it."""
    import json

    import hylos
    from hylos.cli.main import main
    from hylos.posture.slope_map import slope_map

    vehicle = hylos.HylosClosedForm()
    kw = dict(postures=("nominal",), resolution=math.radians(2.0),
              heading_resolution=math.radians(45.0))  # fmt: skip
    fa = slope_map(vehicle, **kw)
    st = slope_map(vehicle, stability_method="static", **kw)
    np.testing.assert_allclose(
        np.degrees(st.limits["stability"]), np.degrees(fa.limits["stability"]), atol=0.5
    )
    assert st.to_dict()["margin_unit"] == "m" and st.margin[0, 0, 0] == pytest.approx(0.15, 0.1)
    assert np.all((st.margin > 0) == (fa.margin > 0))
    base = ["optimize", "--slope", "20", "--heading", "90", "--json"]
    assert main(base) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main(base + ["--stability", "static"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["phi"] == pytest.approx(plain["phi"], rel=1e-9)
    assert d["stability_method"] == "static" and d["margin_unit"] == "m"
    assert 0 < d["stability_margin_m"] < 0.3
