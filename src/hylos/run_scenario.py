"""Run a scenario from Python in one call: :func:`simulate` (what ``hylos simulate`` runs).

The engine is the scenario's (``[sim] engine``: ``"kinematic"`` or ``"mujoco"``); the engines
registered by plug-ins (MuJoCo) are loaded on the first call, so no set-up is needed::

    import hylos
    log = hylos.simulate("paper-sim-irregular", engine="kinematic", duration=5.0)
    log = hylos.simulate("paper-exp-slopes", settings={"terrain.second_deg": 30})
    log["margin"].min()          # stability margin m_s [rad], Eq. 10
    log.to_pandas()              # one column per channel entry (needs pandas)

Nothing is written to disk: save the log with :meth:`hylos.sim.log.SimLog.save`.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from hylos.errors import ScenarioError
from hylos.sim.log import SimLog
from hylos.sim.scenario import ENGINES, Scenario, load_plugins, load_scenario


class InvalidRunWarning(UserWarning):
    """The engine ran to its end but the run is not valid (e.g. MuJoCo's safety monitor found
    the wheels carrying less than half the weight); ``log.meta["summary_extra"]`` says why."""


def simulate(
    scenario: Scenario | str | Path,
    *,
    settings: Mapping[str, Any] | None = None,
    progress: Callable[[float, float], None] | None = None,
    **overrides: Any,
) -> SimLog:
    """Run ``scenario`` and return its :class:`~hylos.sim.log.SimLog`.

    Parameters
    ----------
    scenario : a :class:`~hylos.sim.scenario.Scenario`, a built-in scenario name
        (:data:`hylos.sim.BUILTIN_SCENARIOS`) or the path of a scenario TOML file.
    settings : dotted scenario-file keys to set before the file is validated, as
        ``hylos simulate --set`` (``{"mujoco.tyre_stiffness": 0, "terrain.slope_deg": 10}``,
        the file's units); needs a scenario name or path.
    progress : optional callback ``(t, duration)`` [s], called as the run goes.
    overrides : fields of :class:`~hylos.sim.scenario.Scenario` to replace, validated like
        the file, in the scenario's units (SI, angles in rad): e.g. ``engine="mujoco"``,
        ``controller="none"``, ``duration=5.0``, ``speed=0.1``.

    Notes
    -----
    A run that the engine marks not valid gives an :class:`InvalidRunWarning` (the log is
    returned all the same, its ``meta["summary_extra"]["valid"]`` False); a tip-over is a
    result, reported in the log's metadata and its ``margin`` channel.
    """
    load_plugins()
    if isinstance(scenario, Scenario):
        if settings:
            raise ScenarioError(
                "simulate(): settings= (dotted file keys) need a scenario name or TOML path; "
                "for a Scenario object pass its fields as keyword overrides"
            )
        sc = scenario
    elif isinstance(scenario, (str, Path)):
        sc = load_scenario(scenario, dict(settings) if settings else None)
    else:
        raise ScenarioError(
            f"simulate() needs a Scenario, a built-in scenario name or a TOML path; got "
            f"{type(scenario).__name__}"
        )
    if overrides:
        fields = {f.name for f in dataclasses.fields(Scenario)} - {"source", "extra"}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise ScenarioError(
                f"simulate(): unknown scenario field(s) {', '.join(unknown)}; choose among "
                f"{', '.join(sorted(fields))}"
            )
        if "engine" in overrides and overrides["engine"] not in ENGINES:
            raise ScenarioError(
                f"simulate(): engine {overrides['engine']!r} unknown; choose one of "
                f"{', '.join(sorted(ENGINES))}"
            )
        sc = sc.with_overrides(**overrides)
    if sc.engine == "mujoco":
        from hylos.sim.mujoco.scenario_engine import run_mujoco

        log = run_mujoco(sc, progress=progress)
    else:
        log = ENGINES[sc.engine](sc)
        if progress is not None and len(log):
            progress(float(log.time[-1]), sc.duration)
    extra = log.meta.get("summary_extra", {})
    if not extra.get("valid", True):
        warnings.warn(
            f"{sc.name}: the run is not valid ({extra.get('tipped_over_reason', 'see meta')})",
            InvalidRunWarning,
            stacklevel=2,
        )
    return log
