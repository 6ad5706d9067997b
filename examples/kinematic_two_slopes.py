"""Drive Hylos over the paper's two slopes (18 then 34 deg, heading 38 deg, 0.15 m/s) in the
kinematic simulator, with sub-optimal posture control, and plot pitch and roll (Fig. 14 style).

Run: python examples/kinematic_two_slopes.py [OUT.png]
"""

import math
import sys

from hylos.control.controller import PostureController
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.report.timeseries_figures import plot_pitch_roll
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.profile import two_slopes


def main() -> None:
    out = sys.argv[1] if len(sys.argv) > 1 else "pitch_roll.png"
    vehicle = HylosClosedForm()
    sim = KinematicSimulator(vehicle, two_slopes(), PostureController(vehicle))
    log = sim.run(50.0, [0.15, 0.0, 0.0], yaw=math.radians(38), heading_gain=1.0)
    print(
        f"max |pitch| {math.degrees(abs(log['pitch']).max()):.2f} deg, "
        f"max |roll| {math.degrees(abs(log['roll']).max()):.2f} deg, "
        f"min m_s {log['margin'].min():.3f} rad"
    )
    plot_pitch_roll(log, out)
    print("wrote", out)


if __name__ == "__main__":
    main()
