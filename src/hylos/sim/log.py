"""Engine-independent time-series logs: in-memory NumPy channels, CSV and Parquet writers.

A :class:`SimLog` is a set of named *channels*, each an array whose first axis is time (the
``time`` channel, [s]), plus JSON-friendly metadata. Every engine (kinematic, MuJoCo) writes the
same standard channels (:data:`STANDARD_CHANNELS`, units and frames listed there) and may add
its own. For files, each channel is flattened to scalar columns named ``<channel>_<label>``
with the labels given at construction (e.g. ``q_FL_hip``, ``force_FR_n``, ``p_x_RL``).

Build a log sample by sample with :class:`LogBuilder` (``append`` a dict of arrays, then
``build``), write it with :meth:`SimLog.to_csv` / :meth:`SimLog.to_parquet` (Parquet needs
``pyarrow``: ``pip install 'hylos[parquet]'``) or :meth:`SimLog.save`.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from hylos.errors import HylosError, InvalidParameterError
from hylos.outputs import atomic_path

#: The channels every engine writes: name -> (unit, description).
STANDARD_CHANNELS: dict[str, tuple[str, str]] = {
    "time": ("s", "simulated time"),
    "position": ("m", "platform origin G, world frame (x, y, z)"),
    "yaw": ("rad", "platform yaw"),
    "pitch": ("rad", "platform pitch (REP-103, > 0 nose down)"),
    "roll": ("rad", "platform roll (REP-103, > 0 left side up)"),
    "ground_pitch": ("rad", "pitch of the average plane of the contacts at the platform yaw"),
    "ground_roll": ("rad", "roll of the average plane of the contacts (Fig. 14 'ground')"),
    "q": ("rad", "joint positions per leg and slot"),
    "qdot": ("rad/s", "joint rates applied per leg and slot"),
    "steering_cmd": ("rad", "steering angle commands"),
    "p": ("rad, m", "posture vector (roll, pitch, z_g, x_i) from the true contacts, Eq. 15"),
    "p_target": ("rad, m", "posture target p*"),
    "in_contact": ("bool", "wheel touches the ground"),
    "gap": ("m", "wheel-ground distance along the normal (> 0 in the air)"),
    "force": ("N", "contact force (f_t, f_l, f_n) of the ground on each wheel, contact frame"),
    "rho": ("1", "traction ratio |f_tangential| / f_n (Eq. 11; inf when f_n <= 0)"),
    "theta": (
        "rad",
        "tip-over stability angle of each axis of the support cycle (Eq. 10); NaN for an axis "
        "through a wheel that is off the ground (the margin then includes the axis joining its "
        "neighbours)",
    ),
    "margin": ("rad", "stability margin m_s = min theta_i (Eq. 10)"),
    "axis_static_margin": (
        "m",
        "static stability margin d_i of each tip-over axis: signed horizontal distance of the "
        "COM from the vertical plane through the axis (hylos.criteria.margins); NaN as theta",
    ),
    "static_margin": ("m", "static stability margin S = min d_i over the support polygon"),
    "axis_energy_margin": (
        "J",
        "energy stability margin E_i of each tip-over axis (Messuri & Klein): work to lift the "
        "COM over the axis; NaN as theta",
    ),
    "energy_margin": ("J", "energy stability margin E = min E_i over the support polygon"),
    "phi": ("1", "posture objective Phi (Eq. 12; inf when not admissible)"),
    "speed_scale": ("1", "speed-limit scale factor of the command (1: not saturated)"),
    "speed_saturated": ("bool", "the command was scaled by the actuator speed limits"),
    "joint_limited": ("bool", "a joint rate was clipped at its position limit, per joint"),
    "steering_limited": ("bool", "a steering command was clipped (range or speed)"),
}


def standard_labels(vehicle) -> dict[str, tuple[tuple[str, ...], ...]]:
    """Column labels of the standard channels for ``vehicle`` (legs, joints, posture names,
    tip-over axes), shared by every engine."""
    from hylos.analysis import axis_names
    from hylos.model.vehicle import INERT
    from hylos.posture.vector import posture_names

    legs = tuple(vehicle.leg_names)
    # a leg with fewer joints than the widest is padded with inert slots (hylos.model.vehicle):
    # their label is None, so they get no column (they are not joints of the vehicle's file)
    roles = getattr(vehicle, "joint_roles", None)
    joints = tuple(
        None if roles is not None and roles[i][j] == INERT else name
        for i, leg in enumerate(vehicle.joint_names)
        for j, name in enumerate(leg)
    )
    return {
        "position": (("x", "y", "z"),),
        "q": (joints,),
        "qdot": (joints,),
        "joint_limited": (joints,),
        "steering_cmd": (legs,),
        "p": (posture_names(legs),),
        "p_target": (posture_names(legs),),
        "in_contact": (legs,),
        "gap": (legs,),
        "force": (legs, ("t", "l", "n")),
        "rho": (legs,),
        "theta": (axis_names(vehicle),),
        "axis_static_margin": (axis_names(vehicle),),
        "axis_energy_margin": (axis_names(vehicle),),
        "steering_limited": (legs,),
    }


def _suffixes(labels: Sequence[Sequence[str | None]]) -> list[str | None]:
    """Column suffixes of a channel's entries (row-major); None where a label is None (an
    entry with no column: an inert padding slot)."""
    out: list[str | None] = [""]
    for axis in labels:
        out = [
            None if a is None or b is None else (f"{a}_{b}" if a else str(b))
            for a in out
            for b in axis
        ]
    return out


@dataclass(frozen=True)
class SimLog:
    """A time series of named channels (first axis: time) with metadata.

    Attributes
    ----------
    channels : read-only mapping name -> read-only array (T, ...).
    labels : name -> per trailing axis, the labels of its entries (for column names).
    meta : JSON-friendly metadata (engine, vehicle, terrain, scenario, leg and joint names...).
    """

    channels: Mapping[str, np.ndarray]
    labels: Mapping[str, tuple[tuple[str, ...], ...]]
    meta: Mapping[str, Any]

    def __post_init__(self) -> None:
        if "time" not in self.channels:
            raise InvalidParameterError("a log needs a 'time' channel")
        n = len(self.channels["time"])
        frozen = {}
        for name, arr in self.channels.items():
            a = np.array(arr, copy=True)
            if a.shape[:1] != (n,):
                raise InvalidParameterError(
                    f"log channel {name!r} has {a.shape[:1]} samples; 'time' has {n}"
                )
            a.setflags(write=False)
            frozen[name] = a
        object.__setattr__(self, "channels", MappingProxyType(frozen))
        object.__setattr__(self, "labels", MappingProxyType(dict(self.labels)))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(
                f"log has no channel {name!r}; channels are: {', '.join(self.channels)}"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name in self.channels

    def __len__(self) -> int:
        return len(self.channels["time"])

    @property
    def time(self) -> np.ndarray:
        return self.channels["time"]

    def __repr__(self) -> str:
        """Engine, vehicle, scenario, samples, time span and channel shapes (no values)."""
        who = ", ".join(
            f"{key}={self.meta[key]!r}"
            for key in ("engine", "vehicle", "scenario")
            if key in self.meta
        )
        t = self.channels["time"]
        span = f"t = {t[0]:.3f}..{t[-1]:.3f} s" if len(t) else "empty"
        shapes = ", ".join(
            name + ("" if arr.ndim == 1 else str(arr.shape[1:]).replace(",)", ")"))
            for name, arr in self.channels.items()
        )
        return f"SimLog({who}{', ' if who else ''}{len(t)} samples, {span}; channels: {shapes})"

    def to_pandas(self):
        """A :class:`pandas.DataFrame`: one column per entry, named as in the CSV
        (``<channel>_<label>``, e.g. ``force_FL_n``), indexed by ``time`` [s]; booleans stay
        booleans; :attr:`meta` in ``DataFrame.attrs``. Needs pandas (``pip install
        'hylos[pandas]'``)."""
        try:
            import pandas as pd
        except ImportError:
            raise HylosError(
                "SimLog.to_pandas() needs pandas: pip install 'hylos[pandas]' (or pandas); "
                "SimLog.columns() gives the same columns as NumPy arrays"
            ) from None
        frame = pd.DataFrame(self._columns(bool_as_int=False)).set_index("time")
        frame.attrs.update(json.loads(json.dumps(dict(self.meta), default=str)))
        return frame

    def columns(self) -> dict[str, np.ndarray]:
        """Flattened 1-D columns ``<channel>_<label>`` (booleans as 0/1 ints)."""
        return self._columns(bool_as_int=True)

    def _columns(self, bool_as_int: bool) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for name, arr in self.channels.items():
            flat = arr.reshape(len(arr), -1)
            if arr.dtype == bool and bool_as_int:
                flat = flat.astype(np.int8)
            if arr.ndim == 1:
                out[name] = flat[:, 0]
                continue
            labels = self.labels.get(name)
            if labels is None or math.prod(len(x) for x in labels) != flat.shape[1]:
                labels = tuple(tuple(str(i) for i in range(s)) for s in arr.shape[1:])
            for j, suffix in enumerate(_suffixes(labels)):
                if suffix is not None:
                    out[f"{name}_{suffix}"] = flat[:, j]
        return out

    def to_csv(self, path: str | Path) -> Path:
        """Write every column to a CSV file (header row, one row per sample).

        Written under a temporary name and renamed when complete (:mod:`hylos.outputs`).
        """
        path = Path(path)
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([cols[n].astype(float) for n in names])
        with atomic_path(path) as tmp:
            np.savetxt(tmp, data, fmt="%.10g", delimiter=",", header=",".join(names), comments="")
        return path

    def to_parquet(self, path: str | Path) -> Path:
        """Write every column to a Parquet file (needs pyarrow); metadata in the schema.

        Written under a temporary name and renamed when complete (:mod:`hylos.outputs`).
        """
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # pragma: no cover - depends on the environment
            raise HylosError(
                "writing Parquet needs pyarrow: pip install 'hylos[parquet]' (or pyarrow); "
                "CSV needs nothing"
            ) from None
        path = Path(path)
        cols = self.columns()
        table = pa.table(cols)
        meta = {b"hylos": json.dumps(dict(self.meta), default=str).encode()}
        table = table.replace_schema_metadata(meta)
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
        return path

    def save(self, directory: str | Path, formats: Sequence[str] = ("csv",), stem: str = "log"):
        """Write the log in each format ("csv", "parquet") under ``directory``; returns paths."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = []
        for fmt in formats:
            if fmt == "csv":
                paths.append(self.to_csv(directory / f"{stem}.csv"))
            elif fmt == "parquet":
                paths.append(self.to_parquet(directory / f"{stem}.parquet"))
            else:
                raise InvalidParameterError(
                    f"log format {fmt!r} unknown; choose among csv, parquet"
                )
        return paths


class LogBuilder:
    """Accumulate samples (dicts of arrays) and build a :class:`SimLog`.

    Parameters
    ----------
    labels : channel -> labels of its trailing axes (see :class:`SimLog`).
    meta : metadata.
    """

    def __init__(
        self,
        labels: Mapping[str, tuple[tuple[str, ...], ...]] | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        self._rows: dict[str, list[np.ndarray]] = {}
        self.labels = dict(labels or {})
        self.meta = dict(meta or {})

    def append(self, **values: Any) -> None:
        """Add one sample: each keyword is a channel (same channels every call)."""
        if self._rows and set(values) != set(self._rows):
            missing = set(self._rows) ^ set(values)
            raise InvalidParameterError(f"log sample channels differ: {sorted(missing)}")
        for k, v in values.items():
            self._rows.setdefault(k, []).append(np.array(v, copy=True))

    def extend(self, **values: np.ndarray) -> None:
        """Add many samples at once (first axis: samples)."""
        for k, v in values.items():
            self._rows.setdefault(k, []).extend(np.asarray(v))

    def build(self, **extra: np.ndarray) -> SimLog:
        """The log; ``extra`` channels (full arrays) are added as they are."""
        channels = {k: np.stack(v) for k, v in self._rows.items()}
        channels.update(extra)
        return SimLog(channels=channels, labels=self.labels, meta=self.meta)


def read_csv_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV written by :meth:`SimLog.to_csv` back into flat columns (for checks)."""
    with Path(path).open() as fh:
        reader = csv.reader(fh)
        names = next(reader)
        rows = [[float(x) for x in row] for row in reader]
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {n: data[:, i] for i, n in enumerate(names)}
