"""Analyse the rigid nominal posture of Hylos on slopes of increasing angle (side slope).

Run: python examples/analyze_slope.py
"""

import math

import hylos


def main() -> None:
    vehicle = hylos.HylosClosedForm()
    print(f"{'slope [deg]':>12}{'m_s [deg]':>11}{'rho_max':>9}  verdict")
    for slope_deg in range(0, 45, 5):
        q, pose, terrain = hylos.nominal_on_slope(vehicle, math.radians(slope_deg), math.pi / 2)
        r = hylos.analyze(vehicle, q, pose, terrain)
        e = r.evaluation
        verdict = ("stable" if r.stable else "tips over") + (
            ", controllable" if r.controllable else ", slips"
        )
        print(f"{slope_deg:>12}{math.degrees(e.margin):>11.2f}{e.rho.max():>9.3f}  {verdict}")


if __name__ == "__main__":
    main()
