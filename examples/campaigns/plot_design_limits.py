"""The design study's figure (docs/campaigns.md): usable slope of the three postures over the
half-gauge l_y x leg link l_1, and the single changes of l_2 and l_x, from a finished run of
``hylos sweep examples/campaigns/design_limits.toml --out DIR``.

Run: python examples/campaigns/plot_design_limits.py DIR [OUT.png]
"""

import csv
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

POSTURES = ("nominal", "suboptimal", "optimal")


def number(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


def main() -> None:
    folder = Path(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else "design_limits.png"
    with open(folder / "results.csv", encoding="utf-8", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] == "ok"]
    grid = [r for r in rows if r["vehicle.l_y"] and r["vehicle.l_1"]]
    l_y = sorted({number(r["vehicle.l_y"]) for r in grid})
    l_1 = sorted({number(r["vehicle.l_1"]) for r in grid})
    fig, axes = plt.subplots(
        1, 4, figsize=(13.5, 3.4), gridspec_kw={"width_ratios": [1, 1, 1, 1.1]}
    )
    values = {p: np.full((len(l_1), len(l_y)), np.nan) for p in POSTURES}
    for r in grid:
        i, j = l_1.index(number(r["vehicle.l_1"])), l_y.index(number(r["vehicle.l_y"]))
        for p in POSTURES:
            values[p][i, j] = number(r[f"{p}.usable_worst_deg"])
    lo = min(np.nanmin(v) for v in values.values())
    hi = max(np.nanmax(v) for v in values.values())
    for ax, p in zip(axes[:3], POSTURES, strict=True):
        image = ax.imshow(
            values[p], origin="lower", aspect="auto", vmin=lo, vmax=hi, cmap="viridis"
        )
        ax.set_xticks(range(len(l_y)), [f"{x:.2f}" for x in l_y])
        ax.set_yticks(range(len(l_1)), [f"{x:.2f}" for x in l_1])
        for i in range(len(l_1)):
            for j in range(len(l_y)):
                ax.text(j, i, f"{values[p][i, j]:.1f}", ha="center", va="center", fontsize=8,
                        color="white")  # fmt: skip
        ax.set_xlabel("half-gauge l_y [m]")
        ax.set_title(f"{p}: usable slope [deg]", fontsize=10)
    axes[0].set_ylabel("leg link l_1 [m]")
    fig.colorbar(image, ax=axes[2], fraction=0.05)
    # the single changes against the default (l_y 0.15, l_1 0.20, l_2 0.20, l_x 0.10)
    base = next(
        r for r in grid if number(r["vehicle.l_y"]) == 0.15 and number(r["vehicle.l_1"]) == 0.2
    )
    labels = ["default"]
    picked = [base]
    for key, name in (("vehicle.l_2", "l_2"), ("vehicle.l_x", "l_x")):
        for r in rows:
            if r.get(key):
                labels.append(f"{name} = {number(r[key]):.2f}")
                picked.append(r)
    x = np.arange(len(picked))
    for k, p in enumerate(POSTURES):
        axes[3].bar(x + (k - 1) * 0.27, [number(r[f"{p}.usable_worst_deg"]) for r in picked],
                    width=0.27, label=p)  # fmt: skip
    axes[3].set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    axes[3].set_ylabel("usable slope [deg]")
    axes[3].set_title("single changes", fontsize=10)
    axes[3].set_ylim(0, 1.25 * axes[3].get_ylim()[1])
    axes[3].legend(fontsize=7, ncol=3, loc="upper center")
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    print("wrote", out)


if __name__ == "__main__":
    main()
