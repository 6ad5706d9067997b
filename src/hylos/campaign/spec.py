"""Campaign files (TOML): a base scenario and its variants, validated and planned.

Layout (every table optional; see docs/campaigns.md)::

    scenario = "paper-exp-slopes"   # built-in name or TOML path (relative to the campaign file)
    study = "simulate"              # or "slope-map" (Fig. 8 limits of each variant's vehicle)
    seed = 0                        # campaign seed: each variant's scenario seed derives from it
    [set]                           # settings of every variant (not swept)
    duration = 10.0
    [grid]                          # Cartesian product of these lists (last key fastest)
    "controller.type" = ["none", "suboptimal"]
    [random]                        # n uniform draws in [lo, hi] per key, seeded; crossed with
    n = 20                          # the grid
    seed = 1
    "vehicle.l_y" = [0.10, 0.25]
    [[case]]                        # explicit variants, after the grid
    "motion.heading_deg" = 45.0
    [outputs]                       # each variant's own outputs under DIR/runs/<id>/
    figures = false                 # its time-series figures
    formats = ["csv"]               # its log
    [plot]                          # figures of the table (hylos.campaign.figures)
    metrics = ["margin_min_rad"]

Keys are the dotted paths of :mod:`hylos.sim.scenario_overrides` (``study = "simulate"``) or
``vehicle.*`` and ``slope_map.*`` (``study = "slope-map"``, :mod:`hylos.campaign.slope_study`).
Every variant is validated before anything runs; a problem raises
:class:`~hylos.errors.CampaignError` naming the file, the key and, for a variant, its settings.

A variant's id is a hash of what defines its run (the study, the base scenario's text and
every setting, its seed included): the same variant has the same id in any campaign, so a rerun
into the same folder finds the variants already done even when the campaign file changed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hylos import limits
from hylos.errors import CampaignError, HylosError

STUDIES = ("simulate", "slope-map")
_TOP = {"scenario", "study", "seed", "name", "description"}
_TABLES = {"set", "grid", "random", "case", "outputs", "plot"}
#: most variants a campaign may plan.
MAX_VARIANTS = 100_000


@dataclass(frozen=True)
class Variant:
    """One run of a campaign: ``settings`` (dotted key -> value, the common ``[set]`` and its
    seed included) and ``swept`` (the values of the swept keys only, for the table)."""

    index: int
    id: str
    settings: dict[str, Any]
    swept: dict[str, Any]
    seed: int | None


@dataclass(frozen=True)
class Campaign:
    """A validated campaign: the base scenario table and the planned variants."""

    name: str
    source: str
    study: str
    base: str  #: the scenario as named (built-in name or resolved path)
    base_data: dict[str, Any]
    base_source: str
    seed: int
    swept_keys: tuple[str, ...]
    variants: tuple[Variant, ...]
    outputs: dict[str, Any]
    plot: dict[str, Any]
    text_hash: str  #: of the campaign file's content
    description: str = ""
    slope_map: dict[str, Any] = field(default_factory=dict)

    def command(self, variant: Variant) -> list[str]:
        """The single command that runs ``variant`` alone (same numbers)."""
        if self.study == "slope-map":
            return ["hylos", "sweep", "(slope-map study: no single command)"]
        cmd = ["hylos", "simulate", self.base]
        for key, value in variant.settings.items():
            cmd += ["--set", f"{key}={toml_value(value)}"]
        return cmd


def toml_value(value: Any) -> str:
    """``value`` as TOML text (what ``--set KEY=...`` reads back to the same value)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise CampaignError(f"value {value!r} cannot be written as TOML")


def canonical(data: Any) -> str:
    """Deterministic JSON text of ``data`` (sorted keys, exact floats)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def derived_seed(campaign_seed: int, settings: dict[str, Any]) -> int:
    """The scenario seed of a variant: a hash of the campaign seed and the variant's settings
    (independent of the order, the worker count and the distribution engine), in [0, 2^31)."""
    digest = hashlib.sha256(f"{campaign_seed}|{canonical(settings)}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def variant_id(study: str, base_hash: str, settings: dict[str, Any]) -> str:
    """``v`` + 12 hex digits of the hash of the study, the base scenario and the settings."""
    text = f"{study}|{base_hash}|{canonical(settings)}"
    return "v" + hashlib.sha256(text.encode()).hexdigest()[:12]


def _bad(source: str, key: str, msg: str) -> CampaignError:
    return CampaignError(f"{source}: {key}: {msg}")


def _check_value(source: str, key: str, value: Any) -> Any:
    """A setting value: number (finite), string, bool, or a list of those."""
    if isinstance(value, float) and not math.isfinite(value):
        raise _bad(source, key, f"{value!r} must be finite")
    if isinstance(value, list):
        for v in value:
            _check_value(source, key, v)
        return value
    if isinstance(value, dict):
        raise _bad(source, key, "a value must be a number, string, bool or list, not a table")
    return value


def _flat_settings(source: str, table: Any, where: str) -> dict[str, Any]:
    """A table of dotted keys -> values; nested TOML tables are read as dotted keys too."""
    if not isinstance(table, dict):
        raise _bad(source, f"[{where}]", "must be a table")
    out: dict[str, Any] = {}

    def walk(prefix: str, t: dict) -> None:
        for key, value in t.items():
            dotted = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(dotted + ".", value)
            else:
                out[dotted] = value

    walk("", table)
    return out


def load_campaign(path: str | Path) -> Campaign:
    """Read, validate and plan the campaign file ``path``."""
    from hylos._textfiles import read_toml_text

    p = Path(path)
    if not p.is_file():
        raise CampaignError(f"campaign file {str(p)!r} does not exist")
    text = read_toml_text(p, CampaignError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{p}: not valid TOML ({exc})") from None
    return campaign_from_dict(data, str(p), base_dir=p.resolve().parent, text=text)


def campaign_from_dict(
    data: dict, source: str = "<dict>", base_dir: Path | None = None, text: str | None = None
) -> Campaign:
    """Validate a parsed campaign table and plan its variants."""
    base_dir = Path.cwd() if base_dir is None else base_dir
    for key in data:
        if key not in _TOP | _TABLES:
            raise _bad(
                source, key, f"unknown key or table; valid: {', '.join(sorted(_TOP | _TABLES))}"
            )
    study = data.get("study", "simulate")
    if study not in STUDIES:
        raise _bad(source, "study", f"{study!r} unknown; choose one of {', '.join(STUDIES)}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _bad(source, "seed", f"{seed!r} must be an integer >= 0")
    name = data.get("name", Path(source).stem if source != "<dict>" else "campaign")
    if not isinstance(name, str) or not name.strip():
        raise _bad(source, "name", f"{name!r} must be a non-empty string")
    common = _flat_settings(source, data.get("set", {}), "set")
    grid = _flat_settings(source, data.get("grid", {}), "grid")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise _bad(source, f"grid.{key}", f"{values!r} must be a non-empty list of values")
        for v in values:
            _check_value(source, f"grid.{key}", v)
    draws = _random_draws(source, data.get("random"))
    cases = data.get("case", [])
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise _bad(source, "[[case]]", "must be an array of tables")
    cases = [_flat_settings(source, c, f"case {k + 1}") for k, c in enumerate(cases)]
    for k, case in enumerate(cases):
        for key, value in case.items():
            _check_value(source, f"case {k + 1}: {key}", value)
    outputs = _outputs(source, data.get("outputs", {}))
    plot = data.get("plot", {})
    if not isinstance(plot, dict):
        raise _bad(source, "[plot]", "must be a table")
    if study == "simulate":
        from hylos.campaign.simulate_study import prepare_base

        base, base_data, base_source, base_hash = prepare_base(data, source, base_dir)
    else:
        from hylos.campaign.slope_study import prepare_base

        base, base_data, base_source, base_hash = prepare_base(data, source, base_dir)
    swept = list(dict.fromkeys([*grid, *(draws[0] if draws else {})]))
    for case in cases:
        swept += [k for k in case if k not in swept]
    for key in swept:
        if key in common:
            raise _bad(source, key, "is both in [set] and swept; keep it in one place")
    combos = _plan(grid, draws, cases, source)
    variants = []
    for index, swept_values in enumerate(combos):
        settings = {**common, **swept_values}
        vseed = None
        if study == "simulate" and "seed" not in settings:
            vseed = derived_seed(seed, settings)
            settings["seed"] = vseed
        elif "seed" in settings:
            vseed = settings["seed"]
        if study == "simulate":
            settings.update(outputs["settings"])
        vid = variant_id(study, base_hash, settings)
        variants.append(Variant(index, vid, settings, dict(swept_values), vseed))
    ids = [v.id for v in variants]
    if len(set(ids)) != len(ids):
        dup = next(v for v in variants if ids.count(v.id) > 1)
        raise _bad(source, "variants", f"two variants are the same run ({dup.swept}); remove one")
    campaign = Campaign(
        name=name.strip(),
        source=source,
        study=study,
        base=base,
        base_data=base_data,
        base_source=base_source,
        seed=seed,
        swept_keys=tuple(swept),
        variants=tuple(variants),
        outputs=outputs,
        plot=plot,
        text_hash=hashlib.sha256((text or canonical(data)).encode()).hexdigest()[:16],
        description=str(data.get("description", "")),
        slope_map={},
    )
    check_variants(campaign)
    from hylos.campaign.figures import check_plot

    check_plot(campaign)
    return campaign


def _random_draws(source: str, table: Any) -> list[dict[str, Any]]:
    """The ``[random]`` draws: n dicts {key: uniform value in [lo, hi]} (NumPy, seeded)."""
    if table is None:
        return []
    if not isinstance(table, dict):
        raise _bad(source, "[random]", "must be a table")
    ranges = _flat_settings(
        source, {k: v for k, v in table.items() if k not in ("n", "seed")}, "random"
    )
    n, seed = table.get("n"), table.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_VARIANTS:
        raise _bad(source, "random.n", f"{n!r} must be an integer in [1, {MAX_VARIANTS}]")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _bad(source, "random.seed", f"{seed!r} must be an integer >= 0")
    if not ranges:
        raise _bad(source, "[random]", 'needs at least one key = [lo, hi], e.g. "vehicle.l_y"')
    for key, rng in ranges.items():
        ok = (
            isinstance(rng, list)
            and len(rng) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rng)
            and all(math.isfinite(x) and abs(x) <= limits.MAX_COORDINATE for x in rng)
            and rng[0] <= rng[1]
        )
        if not ok:
            raise _bad(source, f"random.{key}", f"{rng!r} must be [lo, hi], finite, lo <= hi")
    import numpy as np

    gen = np.random.default_rng(seed)
    draws = []
    for _ in range(n):
        draws.append({k: float(gen.uniform(lo, hi)) for k, (lo, hi) in ranges.items()})
    return draws


def _plan(grid: dict, draws: list, cases: list, source: str) -> list[dict[str, Any]]:
    count = math.prod(len(v) for v in grid.values()) * max(len(draws), 1) + len(cases)
    if count > MAX_VARIANTS:
        raise _bad(source, "variants", f"{count} planned, more than {MAX_VARIANTS}; sweep less")
    combos: list[dict[str, Any]] = []
    if grid or draws:
        keys = list(grid)
        for values in itertools.product(*(grid[k] for k in keys)):
            point = dict(zip(keys, values, strict=True))
            for draw in draws or [{}]:
                combos.append({**point, **draw})
    combos += [dict(c) for c in cases]
    if not combos:
        combos = [{}]  # the base scenario alone
    return combos


def _outputs(source: str, table: Any) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise _bad(source, "[outputs]", "must be a table")
    for key in table:
        if key not in ("figures", "formats"):
            raise _bad(source, f"outputs.{key}", "unknown key; valid keys are figures, formats")
    figures = table.get("figures", False)
    if not isinstance(figures, bool):
        raise _bad(source, "outputs.figures", f"{figures!r} must be true or false")
    formats = table.get("formats", ["csv"])
    if not isinstance(formats, list) or not all(f in ("csv", "parquet") for f in formats):
        raise _bad(source, "outputs.formats", f"{formats!r} must be a list among csv, parquet")
    return {
        "figures": figures,
        "formats": formats,
        # as scenario settings of every simulate variant (recorded in its single command)
        "settings": {"outputs.figure": figures, "outputs.formats": list(formats) or ["csv"]},
    }


def check_variants(campaign: Campaign) -> None:
    """Validate every variant before anything runs (names the first bad one)."""
    if campaign.study == "simulate":
        from hylos.campaign.simulate_study import variant_scenario as build
    else:
        from hylos.campaign.slope_study import variant_options as build
    for v in campaign.variants:
        try:
            build(campaign.base_data, campaign.base_source, v.settings)
        except HylosError as exc:
            shown = ", ".join(f"{k}={toml_value(x)}" for k, x in v.swept.items()) or "base"
            raise CampaignError(f"{campaign.source}: variant {v.index} ({shown}): {exc}") from None
