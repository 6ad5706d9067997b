"""docs/scenarios.md names every key that a scenario file accepts: each section's keys, every
terrain type and its keys, and the MuJoCo engine's [mujoco] tables (a key added to the code
without its documentation fails here)."""

from __future__ import annotations

import re
from pathlib import Path

from hylos.sim import scenario
from hylos.sim.mujoco import scenario_options

DOC = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text("utf-8")
WORDS = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", DOC))


def _undocumented(keys, where):
    return [f"{where}: {key}" for key in keys if key not in WORDS]


def test_every_section_key_is_documented():
    missing = _undocumented(scenario._TOP, "top level")
    for section, keys in scenario._SECTIONS.items():
        assert f"[{section}]" in DOC, section
        missing += _undocumented(keys, f"[{section}]")
    assert not missing, missing


def test_every_terrain_type_and_key_is_documented():
    scenario.load_plugins()  # the MuJoCo plug-in registers the heightfield types
    missing = []
    for name, terrain_type in scenario.TERRAIN_TYPES.items():
        if f"`{name}`" not in DOC:
            missing.append(f"terrain type {name}")
        missing += _undocumented(terrain_type.defaults, f"terrain {name}")
    assert not missing, missing


def test_every_mujoco_key_is_documented():
    missing = _undocumented(scenario_options._TOP, "[mujoco]")
    for name, keys in scenario_options._SUBTABLES.items():
        assert f"[mujoco.{name}]" in DOC, name
        missing += _undocumented(keys, f"[mujoco.{name}]")
    assert not missing, missing
