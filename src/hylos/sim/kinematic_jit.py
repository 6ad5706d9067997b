"""The kinematic simulator's run loop compiled with numba (same equations): the compiler.

:class:`hylos.sim.kinematic.KinematicSimulator` steps a batch of runs with NumPy calls on
(B, n, 3) arrays; for one run those calls, not the arithmetic, set the cost. The compiled
path writes the same step per run, following operation for operation the NumPy methods
``_chain``, ``_contacts``, ``_support``, ``_twist``, ``_step`` and ``_sensed_loads``: one step
agrees to ~3e-15, whole logs to ~1e-12 (rounding amplified by the closed loop; the tests check
1e-9). Its files:

- :mod:`hylos.sim.kinematic_jit_step`: one run's chain (Hylos' closed form, Eq. B-1, B-5),
  disk contacts (paper slip 7), support correction, rolling twist (Eq. 7) and pose
  integration (Eq. A-2 inverted);
- :mod:`hylos.sim.kinematic_jit_batch`: those over a batch (``chain_batch``,
  ``contacts_batch``, ``support_batch``, ``step_batch``; the sensed loads of Eq. 13,
  ``loads_batch``; a logged sample, ``log_row``), also the initial placement's and the event
  steps' entry points;
- :mod:`hylos.sim.kinematic_jit_loop`: a control period in one call (``period_begin`` /
  ``period_run``, for ticks the compiled controller declines), the whole loop with the
  controller's compiled tick inside (``run_full``) and the initial placement (``place_batch``);
- :mod:`hylos.sim.kinematic_jit_criteria`: the quasi-static criteria of the logged samples
  (calling the contacts, Eq. 13 forces and Eq. 10-12 criteria of
  :mod:`hylos.kinetostatics.evaluation_jit`).

This module compiles them (:func:`compiled_kernels`) and keeps numba's cache of them
consistent. Terrains: planes, profiles (``two_slopes``) and heightfields (both
interpolations, both outside policies), by the compiled queries of :mod:`hylos.terrain.jit`
(:func:`terrain_spec`); the caller checks :func:`hylos.terrain.jit.raise_if_off` after each
call (a step off a heightfield whose policy is "raise" stops the period; the terrain's error
is then raised). Vehicles: Hylos' closed form and any vehicle whose legs are a tree of hinges
and slides (:mod:`hylos.model.kinematic_tree`). Other terrains keep the NumPy path.
``HYLOS_JIT=0`` turns the compiled path off.
"""

from __future__ import annotations

from hylos.terrain.jit import (  # noqa: F401 - re-exported for the simulator and the tests
    HEIGHTFIELD,
    PLANE,
    PROFILE,
    terrain_spec,
)

#: the modules of the compiled loop, callees first (each one's globals name its callees).
_MODULES = (
    "hylos.sim.kinematic_jit_step",
    "hylos.sim.kinematic_jit_batch",
    "hylos.sim.kinematic_jit_loop",
    "hylos.sim.kinematic_jit_criteria",
)
#: functions compiled, per module, callees first; the public entry points are the last group.
_STEP = ("solve_into", "_solve_sym3", "_chain_run", "_contacts_run", "_normal_equations")
_STEP += ("_row_added", "_normal_equations_skip")
_STEP += ("_tripod_score", "_tripod_support", "_support_run", "_step_run")
_BATCH = (
    "make_work",
    "same_chain",
    "chain_all",
    "chain_moved",
    "chain_samples",
    "chain_into",
    "contacts_all",
    "contacts_into",
    "support_all",
    "support_into",
    "step_all",
    "step_into",
    "chain_batch",
    "contacts_batch",
    "support_batch",
    "step_batch",
    "loads_batch",
    "log_row",
    "log_geometry",
    "log_posture",
)
_LOOP = ("period_begin_into", "make_log_work", "period_steps", "period_begin", "period_run")
_LOOP += ("place_batch", "place_initial")
_CRITERIA = ("_classical_margins", "_sample_criteria", "criteria_batch")
#: the step loop's callees inlined into it (numba IR; hylos.terrain.jit.inline_into): a call
#: with some twenty array arguments costs ~20 ns (each array unpacked, its reference count
#: taken and given back), of the order of a step piece's arithmetic. Each inlined copy costs
#: compile time (the terrain queries' three kinds in each): the code run once per tick
#: (period_begin_into) stays calls; the logged pose's contacts are a call from the loop to
#: contacts_into, which has them inlined (the logged rows of a 20 s rigid slider4 run on the
#: +-0.23 m grid 0.38 -> 0.23 us per step, bench_kinematic.py --parts; compile +5 %)
_HOT = frozenset({("hylos.sim.kinematic_jit_loop", "period_steps")})
_HOT |= {("hylos.sim.kinematic_jit_batch", "contacts_into")}
#: (solve_into: _solve_sym3's rare LU fallback, a call)
_INLINED = frozenset(_STEP) - {"solve_into"} | {"same_chain", "chain_moved", "contacts_all"}
_INLINED |= {"support_all"}
_INLINED |= {"step_all", "log_row"}
#: where the terrain queries are inlined besides: the logged samples' contacts
#: (evaluation_jit.contacts_run, itself inlined there; four queries per wheel off a plane)
_QUERIES_INLINED = frozenset({("hylos.sim.kinematic_jit_criteria", "_sample_criteria")})
#: the entry points compiled_kernels() returns (run_full added when the controller's tick is).
ENTRY_POINTS = (
    "chain_batch",
    "contacts_batch",
    "support_batch",
    "step_batch",
    "loads_batch",
    "log_row",
    "log_geometry",
    "log_posture",
    "period_begin",
    "period_run",
    "place_batch",
    "place_initial",
    "criteria_batch",
)


def _modules() -> list:
    import importlib

    return [importlib.import_module(name) for name in _MODULES]


def _compile():
    """{name: compiled function} of the entry points, or None (no numba, or HYLOS_JIT=0).

    Each function is compiled once and bound, under its name, in every module of the loop
    that refers to it (numba resolves a kernel's callees through its module's globals)."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    if numba is None:
        return None
    from hylos.geometry.plane_fit import plane_normal_into
    from hylos.model.kinematic_tree import tree_chain_run
    from hylos.terrain.jit import INLINE_CALLERS, compiled_queries, inline_into

    modules = _modules()
    queries = compiled_queries()
    # the kernels embed the terrain queries, the tree chain and the controller's tick (other
    # files: numba's cache only checks a kernel's own file): drop the caches when they changed
    opts = dict(NJIT_OPTIONS, cache=_drop_stale_run_full_cache())

    def bind(name, fn):
        for m in modules:
            if name in vars(m):
                setattr(m, name, fn)

    from hylos.kinetostatics.evaluation_jit import compiled_physics

    evaluation = compiled_physics()  # the one compiled copy of the contacts, Eq. 10-13
    for name in ("contacts_run", "min_norm_forces_run", "criteria_run"):
        bind(name, evaluation[name])
    bind("_height", queries["terrain_height"])
    bind("_normal", queries["terrain_normal"])
    bind("_tree_chain_run", numba.njit(**opts)(tree_chain_run))
    bind("_plane_normal", numba.njit(**opts)(plane_normal_into))
    INLINE_CALLERS.update(_HOT | _QUERIES_INLINED)  # the terrain queries too
    hot = inline_into(_HOT)
    for module, names in zip(modules, (_STEP, _BATCH, _LOOP, _CRITERIA), strict=True):
        for name in names:  # callees first
            inline = hot if name in _INLINED else "never"
            bind(name, numba.njit(inline=inline, **opts)(getattr(module, name)))
    out = {name: getattr(m, name) for m in modules for name in ENTRY_POINTS if name in vars(m)}
    from hylos.control.jit import compiled_tick
    from hylos.control.jit_tree_posture import compiled_posture_tick
    from hylos.control.jit_tree_tick import compiled_tree_tick

    tick = compiled_tick()
    # the tree vehicles' rigid and posture ticks: compiled into run_full (no cache of their
    # own: the stamp of run_full's cache covers their files)
    uncached = numba.njit(**dict(NJIT_OPTIONS, cache=False))
    tree_tick = compiled_tree_tick(uncached)
    posture_tick = compiled_posture_tick(uncached)
    if tick is not None and tree_tick is not None and posture_tick is not None:
        loop = modules[2]
        loop._tick = tick
        loop._tree_tick, loop._tree_tick_work = tree_tick
        loop._tree_posture, loop._tree_posture_work = posture_tick
        loop.run_full = numba.njit(**opts)(loop.run_full)
        out["run_full"] = loop.run_full
    return out


def _drop_stale_run_full_cache() -> bool:
    """Delete the compiled loop's numba cache files if a file its kernels embed changed since
    they were written (this file, which says what is inlined where; the loop's own files,
    every file of hylos/control/ (the controller's tick and its callees), hylos/terrain/jit.py,
    hylos/model/kinematic_tree.py, hylos/kinetostatics/evaluation_jit.py and contact.py,
    hylos/geometry/plane_fit.py; a stamp file holds their hash,
    :func:`hylos._compile_cache.drop_stale_cache`); True if caching is safe."""
    from pathlib import Path

    import hylos.control.jit as jit_module
    import hylos.geometry.plane_fit as plane_module
    import hylos.kinetostatics.contact as contact_module
    import hylos.kinetostatics.evaluation_jit as evaluation_module
    import hylos.model.kinematic_tree as tree_module
    import hylos.terrain.jit as terrain_module
    from hylos._compile_cache import drop_stale_cache

    control = sorted(str(f) for f in Path(jit_module.__file__).parent.glob("*.py"))
    modules = (terrain_module, tree_module, evaluation_module, contact_module, plane_module)
    return drop_stale_cache(
        __file__, "kinematic_jit*.*-*.nb*", "kinematic_jit.run_full.jit-sha256",
        control + [__file__] + [m.__file__ for m in (*modules, *_modules())],
    )  # fmt: skip


_COMPILED: list = []


def compiled_kernels() -> dict | None:
    """The compiled entry points (compiled or loaded from the cache on first use), or None."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]
