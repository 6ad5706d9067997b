"""Figures of a campaign table: a metric against one swept key (line) or two (heat map).

``[plot]`` in the campaign file (or ``hylos sweep --plot METRIC``)::

    [plot]
    metrics = ["margin_min_rad"]   # columns of results.csv
    x = "vehicle.l_y"              # default: the first swept key
    y = "vehicle.l_1"              # default: the second swept key, if any (heat map)
    by = "controller.type"         # optional, line plots only: one line per value
    reduce = "min"                 # over the other swept keys: min, max or mean (default)

Each metric gives ``DIR/<metric>.png``, drawn from the ``ok`` rows that set the axis keys
(failed variants have no numbers; a ``[[case]]`` of another key is not on the axes). A figure
is left out, with a note, when the metric is not in the table or has no finite value.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from hylos.errors import CampaignError

REDUCERS = ("min", "max", "mean")
_PLOT_KEYS = ("metrics", "x", "y", "by", "reduce")


def _safe_name(metric: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", metric).strip("._") or "metric"


def plot_spec(campaign, extra_metrics: list[str] | None = None) -> dict[str, Any]:
    """The checked ``[plot]`` table with the ``--plot`` metrics added."""
    table = dict(campaign.plot)
    metrics = list(table.get("metrics", [])) + list(extra_metrics or [])
    swept = list(campaign.swept_keys)
    x = table.get("x", swept[0] if swept else None)
    y = table.get("y", swept[1] if len(swept) > 1 and "by" not in table else None)
    return {
        "metrics": list(dict.fromkeys(metrics)),
        "x": x,
        "y": y,
        "by": table.get("by"),
        "reduce": table.get("reduce", "mean"),
    }


def check_plot(campaign, extra_metrics: list[str] | None = None) -> None:
    """Refuse a ``[plot]`` table that cannot be drawn (names the key)."""
    src = campaign.source
    for key in campaign.plot:
        if key not in _PLOT_KEYS:
            raise CampaignError(f"{src}: plot.{key}: unknown key; valid: {', '.join(_PLOT_KEYS)}")
    metrics = campaign.plot.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) and m for m in metrics):
        raise CampaignError(f"{src}: plot.metrics: {metrics!r} must be a list of column names")
    spec = plot_spec(campaign, extra_metrics)
    for key in ("x", "y", "by"):
        value = campaign.plot.get(key)
        if value is not None and value not in campaign.swept_keys:
            raise CampaignError(
                f"{src}: plot.{key}: {value!r} is not a swept key; swept: "
                + (", ".join(campaign.swept_keys) or "none")
            )
    if spec["reduce"] not in REDUCERS:
        raise CampaignError(f"{src}: plot.reduce: {spec['reduce']!r}; choose one of min, max, mean")
    if spec["metrics"] and spec["x"] is None:
        raise CampaignError(f"{src}: [plot]: nothing is swept, so there is no axis to plot on")


def figure_names(campaign, extra_metrics: list[str] | None = None) -> list[str]:
    return [f"{_safe_name(m)}.png" for m in plot_spec(campaign, extra_metrics)["metrics"]]


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, (int, float)):
        return float(value) if math.isfinite(value) else None
    return None


def _axis(values: list[Any]) -> tuple[list[Any], bool]:
    """Sorted distinct values and whether they are numbers."""
    distinct = list(dict.fromkeys(_key(v) for v in values))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct)
    return (sorted(distinct) if numeric else distinct), numeric


def _key(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _reduce(values: list[float], how: str) -> float:
    if how == "min":
        return min(values)
    if how == "max":
        return max(values)
    return sum(values) / len(values)


def draw(campaign, rows: list[dict], out: Path, extra_metrics=None) -> tuple[list[Path], list[str]]:
    """Draw every asked metric; (files written, notes on figures left out)."""
    spec = plot_spec(campaign, extra_metrics)
    if not spec["metrics"]:
        return [], []
    files, notes = [], []
    for metric in spec["metrics"]:
        points = plot_points(rows, spec, metric)
        if not points:
            notes.append(f"figure {metric}: no finite value of {metric!r} in the ok rows; left out")
            continue
        path = out / f"{_safe_name(metric)}.png"
        if spec["y"] is not None:
            _heat_map(points, spec, metric, path, campaign.name)
        else:
            _lines(points, spec, metric, path, campaign.name)
        files.append(path)
    return files, notes


def plot_points(rows: list[dict], spec: dict[str, Any], metric: str) -> list[tuple[dict, float]]:
    """(row, value) of the ``ok`` rows with a finite ``metric`` that set every axis key (a
    ``[[case]]`` of another key is not on the figure)."""
    axes = [k for k in (spec["x"], spec["y"]) if k is not None]
    points = []
    for row in rows:
        value = _number(row.get(metric))
        if row.get("status") != "ok" or value is None:
            continue
        if all(row.get(k) is not None for k in axes):
            points.append((row, value))
    return points


def _lines(points, spec, metric: str, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from hylos.outputs import save_figure

    x_key, by = spec["x"], spec["by"]
    groups: dict[Any, dict[Any, list[float]]] = {}
    for row, value in points:
        groups.setdefault(_key(row.get(by)) if by else None, {}).setdefault(
            _key(row.get(x_key)), []
        ).append(value)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    xs_all, numeric = _axis([row.get(x_key) for row, _ in points])
    for label, series in groups.items():
        xs = [x for x in xs_all if x in series]
        ys = [_reduce(series[x], spec["reduce"]) for x in xs]
        pos = xs if numeric else [xs_all.index(x) for x in xs]
        ax.plot(pos, ys, marker="o", label=f"{by} = {label}" if by else None)
    if not numeric:
        ax.set_xticks(range(len(xs_all)), [str(x) for x in xs_all])
    ax.set_xlabel(x_key)
    ax.set_ylabel(metric + ("" if spec["reduce"] == "mean" else f" ({spec['reduce']})"))
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if by:
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)


def _heat_map(points, spec, metric: str, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    from hylos.outputs import save_figure

    x_key, y_key = spec["x"], spec["y"]
    xs, _ = _axis([row.get(x_key) for row, _ in points])
    ys, _ = _axis([row.get(y_key) for row, _ in points])
    cells: dict[tuple, list[float]] = {}
    for row, value in points:
        cells.setdefault((_key(row.get(x_key)), _key(row.get(y_key))), []).append(value)
    grid = np.full((len(ys), len(xs)), np.nan)
    for (x, y), values in cells.items():
        grid[ys.index(y), xs.index(x)] = _reduce(values, spec["reduce"])
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:g}" if isinstance(x, float) else str(x) for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" if isinstance(y, float) else str(y) for y in ys])
    for i in range(len(ys)):
        for j in range(len(xs)):
            if math.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="white")  # fmt: skip
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    label = metric + ("" if spec["reduce"] == "mean" else f" ({spec['reduce']})")
    fig.colorbar(image, ax=ax, label=label)
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
