"""Fuzz: the file loaders - scenario TOML, Hylos parameter TOML, MJCF, URDF, sidecar (issue 12,
item 8).

Generated and mutated files (random keys, values and types, NaN/inf/huge numbers, broken XML,
non-UTF-8 bytes) must load into a valid object or raise a :class:`hylos.errors.HylosError`
subclass; a vehicle that loads must then give a finite analysis of its nominal posture (or a
named refusal), and a scenario that loads must build its terrain and vehicle (or refuse).
"""

from __future__ import annotations

import re
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

import hylos
from fuzz_helpers import (
    assert_finite,
    check_cli_run,
    check_run_folder,
    dumps_toml,
    examples,
    mutated_table,
    outcome,
    run_cli,
    toml_values,
)
from hylos.model.registry import get_vehicle
from hylos.sim.scenario import load_scenario

SCENARIO_NAMES = ("paper-exp-slopes", "paper-sim-irregular", "paper-exp-irregular")
SCENARIOS = {
    n: tomllib.loads(resources.files("hylos.sim").joinpath("data", f"{n}.toml").read_text())
    for n in SCENARIO_NAMES
}
SCENARIO_KEYS = [
    "duration", "seed", "name", "speed", "start", "dt", "log_hz", "rate_hz", "gain", "gains",
    "posture", "type", "engine", "z_g", "settle_time", "tyre_stiffness", "payload_mass",
    "payload_offset", "timestep", "faults", "safety", "video", "heading_deg", "blend",
]  # fmt: skip
HYLOS_TOML = tomllib.loads(resources.files("hylos.model.data").joinpath("hylos.toml").read_text())
QUADRUPED_XML = resources.files("hylos.model.data").joinpath("quadruped.xml").read_text()

#: byte-level damage done to a file's text
damage = st.sampled_from(["none", "none", "none", "truncate", "non-utf8", "nul", "bom"])


def _damaged(text: str, how: str, where: float) -> bytes:
    data = text.encode()
    cut = int(where * len(data))
    if how == "truncate":
        return data[:cut]
    if how == "non-utf8":
        return data[:cut] + b"\xff\xfe\xc3(" + data[cut:]
    if how == "nul":
        return data[:cut] + b"\x00" + data[cut:]
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    return data


def _write(folder: str, name: str, data: bytes) -> Path:
    path = Path(folder, name)
    path.write_bytes(data)
    return path


# --- scenarios --------------------------------------------------------------------------------
@settings(max_examples=examples(40))
@given(
    st.sampled_from(SCENARIO_NAMES).flatmap(
        lambda n: mutated_table(SCENARIOS[n], extra_keys=SCENARIO_KEYS)
    ),
    damage,
    st.floats(0, 1),
)
def test_scenario_loader_mutated(data, how, where):
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(tmp, "s.toml", _damaged(dumps_toml(data), how, where))
        sc = outcome(load_scenario, str(path))
        if sc is None:
            return
        # what the engines build first: a loaded scenario must build or refuse, by name
        outcome(sc.build_vehicle)
        terrain = outcome(sc.build_terrain)
        if terrain is not None:
            h = outcome(terrain.height, [list(sc.start)])
            if h is not None:
                assert_finite("terrain height at the start", h)


@settings(max_examples=examples(30))
@given(
    st.dictionaries(
        st.one_of(
            st.sampled_from(["terrain", "motion", "sim", "mujoco", "name"]), st.text(max_size=5)
        ),
        toml_values,
        max_size=5,
    ),
    damage,
    st.floats(0, 1),
)
def test_scenario_loader_random(data, how, where):
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(tmp, "r.toml", _damaged(dumps_toml(data), how, where))
        outcome(load_scenario, str(path))


# --- Hylos parameter files --------------------------------------------------------------------
@settings(max_examples=examples(30))
@given(
    mutated_table(HYLOS_TOML, extra_keys=["l_x", "mass", "alpha", "friction"]),
    damage,
    st.floats(0, 1),
)
def test_hylos_params_mutated(data, how, where):
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(tmp, "my_hylos.toml", _damaged(dumps_toml(data), how, where))
        vehicle = outcome(get_vehicle, str(path))
        if vehicle is not None:
            _nominal_analysis(vehicle)


def _nominal_analysis(vehicle) -> None:
    placed = outcome(hylos.nominal_on_slope, vehicle, 0.2, 0.5)
    if placed is None:
        return
    res = outcome(hylos.analyze, vehicle, *placed)
    if res is not None:
        assert_finite("analysis", res.evaluation.forces, res.evaluation.margin)
        assert abs(float(res.evaluation.residual)) < 1e-6


# --- MJCF, URDF, sidecar ----------------------------------------------------------------------
_NUMBER = re.compile(r"-?\d+(\.\d+)?(e-?\d+)?")
NASTY = ["nan", "inf", "-inf", "1e300", "-1e300", "0", "-1", "1e-300", "abc", "", "1 2 3 4 5"]


@st.composite
def mutated_xml(draw, text: str):
    """``text`` with 1-3 numbers replaced by nasty values, or an element removed."""
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["number", "number", "number", "element"]))
        if kind == "number":
            spans = [m.span() for m in _NUMBER.finditer(text)]
            a, b = draw(st.sampled_from(spans))
            text = text[:a] + draw(st.sampled_from(NASTY)) + text[b:]
        else:
            tags = [
                m.span()
                for m in re.finditer(r"<(joint|geom|inertial|mass|limit|body|link)\b[^>]*/>", text)
            ]
            if tags:
                a, b = draw(st.sampled_from(tags))
                text = text[:a] + text[b:]
    return text


def urdf_cart() -> str:
    """A small 4-wheel URDF (hip hinge + wheel per leg), as in tests/test_vehicle_files.py."""
    inertia = '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>'
    links = [
        '<link name="base"><inertial><mass value="5"/>'
        '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'
        '<collision><geometry><box size="0.4 0.3 0.1"/></geometry></collision></link>'
    ]
    joints = []
    for k, leg in enumerate(("FL", "FR", "RL", "RR")):
        x, y = (0.2 if k < 2 else -0.2), (0.15 if k % 2 == 0 else -0.15)
        links.append(
            f'<link name="{leg}_leg"><inertial><mass value="0.3"/>{inertia}</inertial></link>'
        )
        links.append(
            f'<link name="{leg}_tyre"><inertial><mass value="0.2"/>{inertia}</inertial>'
            '<collision><origin rpy="1.5707963267948966 0 0"/><geometry>'
            '<cylinder radius="0.07" length="0.04"/></geometry></collision></link>'
        )
        joints.append(
            f'<joint name="{leg}_hip" type="revolute"><parent link="base"/>'
            f'<child link="{leg}_leg"/><origin xyz="{x} {y} 0"/><axis xyz="0 1 0"/>'
            '<limit lower="-0.8" upper="0.8" effort="20" velocity="1.5"/></joint>'
            f'<joint name="{leg}_wheel" type="continuous"><parent link="{leg}_leg"/>'
            f'<child link="{leg}_tyre"/><origin xyz="0 0 -0.25"/><axis xyz="0 1 0"/></joint>'
        )
    return f'<robot name="cart">{"".join(links + joints)}</robot>'


URDF_CART = urdf_cart()


@settings(max_examples=examples(30))
@given(
    st.sampled_from(["mjcf", "urdf"]).flatmap(
        lambda k: st.tuples(st.just(k), mutated_xml(QUADRUPED_XML if k == "mjcf" else URDF_CART))
    ),
    damage,
    st.floats(0, 1),
)
def test_vehicle_file_mutated(kind_text, how, where):
    kind, text = kind_text
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(tmp, "v.xml" if kind == "mjcf" else "v.urdf", _damaged(text, how, where))
        vehicle = outcome(get_vehicle, str(path))
        if vehicle is not None:
            _nominal_analysis(vehicle)


SIDECAR = {
    "name": "cart",
    "platform": "base",
    "friction": 0.6,
    "legs": [
        {
            "name": leg,
            "joints": [f"{leg}_hip", f"{leg}_wheel"],
            "roles": ["posture", "wheel"],
            "wheel_radius": 0.07,
            "nominal": [0.2, 0.0],
            "speed_limits": [0.7, 30.0],
        }
        for leg in ("FL", "FR", "RL", "RR")
    ],
}


def _sidecar_text(data: dict) -> str:
    legs = data.get("legs")
    rest = {k: v for k, v in data.items() if k != "legs"}
    text = dumps_toml(rest)
    if isinstance(legs, list):
        for leg in legs:
            if isinstance(leg, dict):
                text += "\n[[legs]]\n" + dumps_toml(leg)
    elif legs is not None:
        text = dumps_toml({**rest, "legs": legs})
    return text


@st.composite
def mutated_sidecar(draw):
    import copy

    data = copy.deepcopy(SIDECAR)
    target = draw(st.sampled_from(["top", "leg", "leg", "leg"]))
    if target == "top":
        data = draw(mutated_table(data, extra_keys=["support_cycle", "platform", "friction"]))
    else:
        k = draw(st.integers(0, 3))
        data["legs"][k] = draw(
            mutated_table(data["legs"][k], extra_keys=["wheel_body", "nominal", "roles"])
        )
    return data


@settings(max_examples=examples(30))
@given(mutated_sidecar(), damage, st.floats(0, 1))
def test_sidecar_mutated(data, how, where):
    with tempfile.TemporaryDirectory() as tmp:
        model = _write(tmp, "cart.urdf", URDF_CART.encode())
        _write(tmp, "cart.hylos.toml", _damaged(_sidecar_text(data), how, where))
        vehicle = outcome(get_vehicle, str(model))
        if vehicle is not None:
            _nominal_analysis(vehicle)


# --- a mutated scenario, simulated ------------------------------------------------------------
KINEMATIC_BASE = {k: v for k, v in SCENARIOS["paper-exp-slopes"].items() if k != "mujoco"}


@settings(max_examples=examples(8))
@given(mutated_table(KINEMATIC_BASE, extra_keys=SCENARIO_KEYS))
def test_simulate_mutated_scenario(data):
    """``hylos simulate`` of a mutated kinematic scenario (0.3 s): see check_run_folder."""
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(tmp, "s.toml", dumps_toml(data).encode())
        out = Path(tmp, "run")
        run = run_cli(
            ["simulate", str(path), "--duration", "0.3", "--engine", "kinematic",
             "--no-figure", "--no-progress", "--out", str(out)]
        )  # fmt: skip
        check_cli_run(run, ok_codes=(0, 2, 3))
        check_run_folder(run, out)
