"""The run's summary says when the never-worse guard kept the rigid posture.

A six-wheeler whose legs are one vertical slide each (+-0.08 m, track 0.6 m) cannot level its
body on a 15 deg side slope (it would need 0.6 tan 15 deg = 0.161 m of stroke): the sub-optimal
target is not realisable on any tick, the guard keeps the rigid posture, and the attitude
"errors" of the run are then measured against that rigid posture. Before, the CLI said
"settled within 1 deg at t = 0.00 s" as if the body had been levelled.
"""

from __future__ import annotations

import json

from hylos.cli.main import main
from hylos.cli.simulate import transient_notes


def _lift_six_urdf() -> str:
    """A 32.8 kg URDF six-wheeler (REP-105 frames, ``front_left_lift_joint`` ... names): each
    leg a vertical slide (+-0.08 m) and a wheel (r 0.08 m)."""

    def inertial(m: float) -> str:
        i = max(1e-5, 0.002 * m)
        return (
            f'<inertial><mass value="{m}"/>'
            f'<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
        )

    tyre = (
        '<collision><origin rpy="1.5707963267948966 0 0"/>'
        '<geometry><cylinder radius="0.08" length="0.05"/></geometry></collision>'
    )
    out = [
        '<?xml version="1.0"?>\n<robot name="lift6">\n<link name="base_footprint"/>\n',
        f'<link name="base_link">{inertial(25.0)}'
        '<collision><geometry><box size="0.9 0.5 0.1"/></geometry></collision></link>\n',
        '<joint name="base_footprint_joint" type="fixed"><parent link="base_footprint"/>'
        '<child link="base_link"/><origin xyz="0 0 0.3"/></joint>\n',
    ]
    for fb, x in (("front", 0.4), ("mid", 0.0), ("back", -0.4)):
        for lr, y in (("left", 0.3), ("right", -0.3)):
            p = f"{fb}_{lr}"
            out.append(f'<link name="{p}_lift_link">{inertial(0.5)}</link>\n')
            out.append(
                f'<joint name="{p}_lift_joint" type="prismatic"><parent link="base_link"/>'
                f'<child link="{p}_lift_link"/><origin xyz="{x} {y} -0.05"/><axis xyz="0 0 1"/>'
                '<limit lower="-0.08" upper="0.08" effort="100" velocity="0.05"/></joint>\n'
            )
            out.append(f'<link name="{p}_wheel_link">{inertial(0.8)}{tyre}</link>\n')
            out.append(
                f'<joint name="{p}_wheel_joint" type="continuous"><parent link="{p}_lift_link"/>'
                f'<child link="{p}_wheel_link"/><origin xyz="0 0 -0.17"/><axis xyz="0 1 0"/>'
                '<limit effort="30" velocity="10"/></joint>\n'
            )
    out.append("</robot>\n")
    return "".join(out)


def test_notes_say_the_target_was_never_adopted():
    base = {"controller": "posture", "settling_time_s": 0.0, "settling_band_deg": 1.0}
    base |= {"pitch_error_max_after_settling_deg": 0.0, "roll_error_max_after_settling_deg": 0.0}
    every = transient_notes(base | {"guarded_ticks": 11, "target_ticks": 11, "guard_reason": "x"})
    assert len(every) == 1 and "never adopted" in every[0] and "all 11" in every[0]
    assert not any("settled" in line for line in every)
    some = transient_notes(base | {"guarded_ticks": 3, "target_ticks": 11, "guard_reason": "y"})
    assert some[0].startswith("settled within 1 deg")
    assert any("3 of 11 controller ticks" in line and "y" in line for line in some)
    none = transient_notes(base | {"guarded_ticks": 0, "target_ticks": 11})
    assert not any("guard" in line for line in none)


def test_unlevellable_slide_vehicle_run_says_the_guard_kept_rigid(tmp_path, capsys):
    (tmp_path / "lift6.urdf").write_text(_lift_six_urdf())
    scenario = tmp_path / "side.toml"
    scenario.write_text(
        'name = "lift6_side"\nduration = 2.0\n[vehicle]\nname = "lift6.urdf"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 15.0\n'
        "[motion]\nspeed = 0.1\nheading_deg = 90.0\n"
        '[controller]\ntype = "suboptimal"\nrate_hz = 10.0\n'
        '[sim]\nengine = "kinematic"\ndt = 0.01\nlog_hz = 20.0\n'
        '[outputs]\nformats = ["csv"]\nfigure = false\n'
    )
    out = tmp_path / "out"
    code = main(["simulate", str(scenario), "--out", str(out), "--no-figure", "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["target_ticks"] >= 20 and summary["guarded_ticks"] == summary["target_ticks"]
    assert "not realisable" in summary["guard_reason"]
    assert "posture target never adopted" in text and "settled within" not in text
    # never worse: the run held the rigid posture's margin
    assert summary["tipped_over"] is False


def test_notes_say_how_often_the_steering_look_ahead_slowed_the_posture():
    base = {"controller": "suboptimal", "settling_time_s": 1.0, "settling_band_deg": 1.0}
    base |= {"pitch_error_max_after_settling_deg": 0.1, "roll_error_max_after_settling_deg": 0.2}
    base |= {"guarded_ticks": 0, "target_ticks": 11}
    slowed = transient_notes(base | {"margin_ticks": 9})
    assert any("look-ahead slowed the posture on 9 of 11" in line for line in slowed)
    for quiet in (base | {"margin_ticks": 0}, base | {"margin_ticks": None}, base):
        assert not any("look-ahead" in line for line in transient_notes(quiet))
