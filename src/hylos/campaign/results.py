"""The campaign table: one row per variant, written as ``results.csv`` and ``results.parquet``.

Columns, in this order: ``variant`` (index in the plan), ``id``, one column per swept key
(named by its dotted path), ``seed``, ``status`` (``ok``, ``invalid``, ``failed``), ``error``
(the one-line reason, empty when ok), ``variant_wall_time_s`` (the worker's time for the
variant: scenario, run, files), then every number of the variant's ``summary.json`` under its
own name; a list of numbers ``[a, b]`` becomes ``name[0]``, ``name[1]``; a nested table
``name.key``; text values (engine, controller, ...) are kept; ``outputs`` and ``notes`` are
left out (they are in the variant's folder).

CSV: numbers are written with Python's shortest exact representation (``repr``), so reading
them back gives the very floats of ``summary.json``; true/false for booleans; an empty field
for a missing or undefined value (JSON null). Parquet (needs pyarrow): the same columns, typed.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from hylos.outputs import atomic_open, atomic_path

FIXED_COLUMNS = ("variant", "id")
STATUS_COLUMNS = ("seed", "status", "error", "variant_wall_time_s")
#: summary keys not copied into the table.
SKIPPED_SUMMARY_KEYS = ("outputs", "notes", "scenario_file")


def flatten(summary: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Summary keys -> table columns (lists indexed ``name[k]``, tables dotted)."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if not prefix and key in SKIPPED_SUMMARY_KEYS:
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, (list, tuple)):
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                for k, v in enumerate(value):
                    out[f"{name}[{k}]"] = v
            else:
                out[name] = "; ".join(str(v) for v in value)
        else:
            out[name] = value
    return out


def make_row(variant, answer: dict[str, Any]) -> dict[str, Any]:
    """The row of ``variant`` from its worker's answer."""
    row: dict[str, Any] = {"variant": variant.index, "id": variant.id}
    for key, value in variant.swept.items():
        row[key] = value
    row["seed"] = variant.seed
    row["status"] = answer["status"]
    row["error"] = answer.get("error", "")
    row["variant_wall_time_s"] = answer.get("wall_time_s")
    for key, value in flatten(answer.get("summary") or {}).items():
        if key not in row:
            row[key] = value
    return row


def columns(rows: list[dict[str, Any]], swept_keys) -> list[str]:
    """All columns, fixed ones first, then the summary's in order of first appearance."""
    cols = [*FIXED_COLUMNS, *swept_keys, *STATUS_COLUMNS]
    seen = set(cols)
    for row in rows:
        for key in row:
            if key not in seen:
                seen.add(key)
                cols.append(key)
    return cols


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


def write_csv(path: Path, rows: list[dict[str, Any]], swept_keys) -> Path:
    """``results.csv`` (atomically)."""
    cols = columns(rows, swept_keys)
    with atomic_open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols)
        for row in rows:
            writer.writerow([_cell(row.get(c)) for c in cols])
    return path


def _arrow_column(values: list[Any]):
    import pyarrow as pa

    clean = [None if isinstance(v, float) and not math.isfinite(v) else v for v in values]
    kinds = {type(v) for v in clean if v is not None}
    if kinds and kinds <= {int, float}:
        return (
            pa.array([None if v is None else float(v) for v in clean], pa.float64())
            if (float in kinds)
            else pa.array(clean, pa.int64())
        )
    if kinds == {bool}:
        return pa.array(clean, pa.bool_())
    return pa.array([None if v is None else _cell(v) for v in clean], pa.string())


def write_parquet(path: Path, rows: list[dict[str, Any]], swept_keys) -> Path | None:
    """``results.parquet`` (atomically); None when pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = columns(rows, swept_keys)
    table = pa.table({c: _arrow_column([row.get(c) for row in rows]) for c in cols})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a ``results.csv`` as text (for tests and figures)."""
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))
