"""Heightfield terrain generators: the paper's irregular tracks, random rough ground, holes.

Each returns a :class:`~hylos.terrain.heightfield.HeightfieldTerrain` (the grid convention and
interpolations are described there): :func:`asymmetric_irregular` (the fixed bump profiles of
:data:`ASYMMETRIC_BUMPS`, Figs 9 and 15), :func:`asymmetric_undulations` (the undulations of
:data:`UNDULATIONS` for the simulation, within :data:`UNDULATIONS_BUDGET`),
:func:`random_rough` (seeded fractal roughness) and :func:`with_hole` (a terrain with a hole
cut in). ``hylos.terrain.heightfield`` still exports these names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError
from hylos.terrain.base import MAX_COORDINATE
from hylos.terrain.heightfield import (
    HeightfieldTerrain,
    _extent,
    _pair,
    check_grid_size,
    grid_nodes,
)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _cosine_bump(x: np.ndarray, centre: float, length: float) -> np.ndarray:
    """A raised-cosine bump of unit height and base ``length`` centred at ``centre``."""
    u = (x - centre) / length
    return np.where(np.abs(u) < 0.5, 0.5 * (1 + np.cos(2 * np.pi * u)), 0.0)


#: The fixed profiles of :func:`asymmetric_irregular`: per side, a list of raised-cosine bumps
#: (centre x [m], base length [m], height at scale 1 [m]). Left and right differ on purpose
#: (Figs 9 and 15): the bumps alternate sides and overlap, so pitch and roll vary independently.
ASYMMETRIC_BUMPS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "left": ((1.0, 0.8, 0.05), (2.6, 2.0, 0.18), (4.4, 0.8, 0.05), (5.6, 1.2, -0.05)),
    "right": ((1.6, 0.8, 0.04), (2.7, 1.6, -0.05), (4.0, 0.8, -0.03), (5.0, 1.4, 0.12)),
}


def _track_grid(
    length: float, width: float, cell: float, start: float, generator: str
) -> tuple[np.ndarray, np.ndarray]:
    """Grid coordinates x (along the drive, from ``start``) and y (centred) [m]."""
    nx = grid_nodes(length, cell, generator)
    ny = grid_nodes(width, cell, generator)
    if not (math.isfinite(start) and abs(start) <= MAX_COORDINATE):
        raise InvalidParameterError(
            f"{generator}: start = {start!r} m must be within +-{MAX_COORDINATE:g}"
        )
    check_grid_size(ny, nx, generator)
    return start + cell * np.arange(nx), -width / 2 + cell * np.arange(ny)


def _blend_tracks(hl: np.ndarray, hr: np.ndarray, y: np.ndarray, half_gauge: float) -> np.ndarray:
    """Heights (ny, nx) with profile hl under y = +half_gauge and hr under y = -half_gauge,
    blended across by a smoothstep: h = h_m + h_d (2 S((y + g)/(2 g)) - 1)."""
    hm, hd = 0.5 * (hl + hr), 0.5 * (hl - hr)
    side = 2 * _smoothstep((y + half_gauge) / (2 * half_gauge)) - 1
    return hm[None, :] + side[:, None] * hd[None, :]


def asymmetric_irregular(
    scale: float = 1.0,
    length: float = 7.0,
    width: float = 1.2,
    cell: float = 0.04,
    half_gauge: float = 0.15,
    start: float = -0.8,
    name: str | None = None,
) -> HeightfieldTerrain:
    """The fixed asymmetric irregular terrain (our stand-in for Figs 9 and 15).

    The vehicle drives along world +x from x = 0 (heading 0). The left wheels (y = +half_gauge)
    see the profile ``h_L(x)`` and the right wheels (y = -half_gauge) ``h_R(x)``, each a sum of
    the raised-cosine bumps of :data:`ASYMMETRIC_BUMPS` multiplied by ``scale``. Across the track
    the surface blends the two profiles with a smoothstep::

        h(x, y) = h_m(x) + h_d(x) (2 S((y + g)/(2 g)) - 1),   h_m = (h_L + h_R)/2,
        h_d = (h_L - h_R)/2,  g = half_gauge,  S = smoothstep

    so under each wheel track the height is exactly its side's profile and it stays flat beyond
    the tracks. At ``scale = 1`` (``paper-sim-irregular``) the largest cross-track height
    difference is about 0.25 m over the 0.30 m gauge (with a peak cross slope of about 40 deg):
    the rigid nominal Hylos tips over there at 0.30 m/s. ``scale = 0.5`` is the gentler
    laboratory-like terrain of ``paper-exp-irregular``.

    Parameters
    ----------
    scale : height multiplier [-].
    length : grid length along x [m], starting at ``start``.
    width : grid width along y [m], centred on y = 0.
    cell : grid spacing [m].
    """
    if not (math.isfinite(scale) and scale >= 0):
        raise InvalidParameterError(f"scale = {scale!r}: need a finite number >= 0")
    if not (math.isfinite(half_gauge) and 0 < half_gauge < width / 2):
        raise InvalidParameterError(
            f"half_gauge = {half_gauge!r} m must be in (0, width/2 = {width / 2})"
        )
    x, y = _track_grid(length, width, cell, start, "asymmetric_irregular")
    hl = sum(a * _cosine_bump(x, c, w) for c, w, a in ASYMMETRIC_BUMPS["left"]) * scale
    hr = sum(a * _cosine_bump(x, c, w) for c, w, a in ASYMMETRIC_BUMPS["right"]) * scale
    h = _blend_tracks(hl, hr, y, half_gauge)
    return HeightfieldTerrain(
        h,
        cell,
        (x[0], y[0]),
        name=name or f"asymmetric irregular x{scale:g}",
        description={
            "generator": "asymmetric_irregular",
            "scale": scale,
            "half_gauge_m": half_gauge,
            "bumps": {k: [list(b) for b in v] for k, v in ASYMMETRIC_BUMPS.items()},
        },
    )


def random_rough(
    seed: int,
    extent: Sequence[Sequence[float]] = ((-1.0, 6.0), (-1.0, 1.0)),
    cell: float = 0.04,
    rms: float = 0.03,
    correlation_length: float = 0.4,
    hurst: float = 0.8,
    name: str | None = None,
) -> HeightfieldTerrain:
    """Seeded smooth random rough terrain: filtered Gaussian (fractal) noise.

    White noise from ``np.random.default_rng(seed)`` is shaped in the Fourier domain by the
    power spectrum of a self-affine surface with roll-off, ``P(k) = (1 + (k L)^2)^-(1 + H)``
    (L the correlation length [m], H the Hurst exponent in (0, 1]: rougher for smaller H), made
    zero-mean and scaled to the requested RMS height [m]. The same seed gives the same terrain.
    """
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise InvalidParameterError(f"seed = {seed!r}: need an integer >= 0")
    for label, value, hi in (("rms", rms, 100.0), ("correlation_length", correlation_length, 1e3)):
        ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
        if not (ok and math.isfinite(value) and 0 < value <= hi):
            raise InvalidParameterError(f"{label} = {value!r}: need a number in (0, {hi:g}] m")
    if not (isinstance(hurst, (int, float, np.floating)) and 0 < hurst <= 1):
        raise InvalidParameterError(f"hurst = {hurst!r}: must be in (0, 1]")
    (xa, xb), (ya, yb) = _extent(extent)
    nx = grid_nodes(xb - xa, cell, "random_rough")
    ny = grid_nodes(yb - ya, cell, "random_rough")
    check_grid_size(ny, nx, "random_rough")
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((ny, nx))
    kx = 2 * np.pi * np.fft.rfftfreq(nx, d=cell)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=cell)
    k = np.hypot(ky[:, None], kx[None, :])
    amplitude = (1 + (k * correlation_length) ** 2) ** (-(1 + hurst) / 2)
    h = np.fft.irfft2(np.fft.rfft2(noise) * amplitude, s=(ny, nx))
    h -= h.mean()
    spread = h.std()
    if not (np.isfinite(spread) and spread > 1e-12 * rms):
        raise InvalidParameterError(
            f"random_rough: the filtered noise is flat on this grid (correlation length "
            f"{correlation_length:g} m against a {cell:g} m cell); use a shorter correlation "
            "length or a larger extent"
        )
    h *= rms / spread
    return HeightfieldTerrain(
        h,
        cell,
        (xa, ya),
        name=name or f"random rough seed {seed}",
        description={
            "generator": "random_rough",
            "seed": int(seed),
            "rms_m": rms,
            "correlation_length_m": correlation_length,
            "hurst": hurst,
        },
    )


def with_hole(
    terrain: HeightfieldTerrain,
    center: Sequence[float],
    radius: float,
    depth: float,
    name: str | None = None,
) -> HeightfieldTerrain:
    """A copy of ``terrain`` with a flat-bottomed circular pit (the 'wheel losing contact' fault).

    Every grid node within ``radius`` [m] of ``center`` (x, y) is lowered by ``depth`` [m]; the
    wall is one cell wide (as steep as the grid allows). Choose ``radius`` larger than the wheel
    radius and ``depth`` larger than the leg can reach so that a wheel over the hole hangs free.
    """
    cx, cy = _pair(center, "hole centre")
    for label, value in (("radius", radius), ("depth", depth)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"hole {label} = {value!r}: need a finite number > 0 m")
    X, Y = np.meshgrid(terrain.x, terrain.y)
    inside = np.hypot(X - cx, Y - cy) <= radius
    if not np.any(inside):
        raise InvalidParameterError(
            f"hole at ({cx}, {cy}) m with radius {radius} m contains no grid node of "
            f"{terrain.name!r} (cell {terrain.cell[0]} m); move it onto the grid or enlarge it"
        )
    h = terrain.heights
    h[inside] -= depth
    out = terrain.with_heights(h, name=name or f"{terrain.name} with hole")
    out._description = dict(terrain._description)
    out._description.update({"hole": {"center_m": [cx, cy], "radius_m": radius, "depth_m": depth}})
    return out


# --- asymmetric undulations (the terrain of paper-sim-irregular) --------------------------------
def _plateau(x: np.ndarray, centre: float, top: float, ramp: float) -> np.ndarray:
    """A unit plateau: 1 on ``|x - centre| <= top/2``, 0 beyond ``top/2 + ramp``, smoothstep
    ramps of length ``ramp`` [m] in between (C1; largest slope 1.5/ramp [1/m])."""
    return _smoothstep((top / 2 + ramp - np.abs(x - centre)) / ramp)


#: The fixed profiles of :func:`asymmetric_undulations`: per side, smooth plateaus
#: (centre x [m], top length [m], ramp length [m], height [m]); ``top = 0`` is a smooth bump of
#: base ``2 ramp``. A broad ridge under the left track and a broad hollow under the right one
#: hold a left-right height difference of 0.22 m (ground roll 36.3 deg, beyond the rigid
#: nominal posture's side tip angle of 35.1 deg); the bumps at x = 1.6 and 5.7 m are the same on
#: both sides (pitch only, no twist), those at 0.95 (left) and 5.1 m (right) one-sided. The
#: design budget is in :func:`asymmetric_undulations`; :data:`UNDULATIONS_BUDGET` its bounds.
UNDULATIONS: dict[str, tuple[tuple[float, float, float, float], ...]] = {
    "left": (
        (0.95, 0.0, 0.45, 0.020),
        (1.60, 0.0, 0.40, 0.040),
        (3.50, 0.90, 2.60, 0.125),
        (5.70, 0.0, 0.45, -0.040),
    ),
    "right": (
        (1.60, 0.0, 0.40, 0.040),
        (3.55, 0.80, 2.65, -0.095),
        (5.10, 0.0, 0.45, 0.020),
        (5.70, 0.0, 0.45, -0.040),
    ),
}


#: The design bounds of :func:`asymmetric_undulations` (checked on the grid in
#: ``tests/test_sim_terrain.py``), for Hylos at v = 0.30 m/s:
#: ``rigid_tip_difference_m``: left-right difference d at the rigid side tip angle (35.1 deg
#: over the 0.30 m gauge); ``difference_min_peak_m`` / ``tip_length_min_m``: the wheels' d must
#: reach this [m] and stay >= the tip difference over this length [m]; ``difference_slope_max``
#: (|dd/dx|), ``leg_slope_max`` (|de_i/dx|, 0.06 m/s = half the hip's 0.12 m/s) and
#: ``twist_slope_per_leg_max`` (|dtau/dx| / 4 <= k_w / v = 0.01 / 0.30) [m/m];
#: ``leg_extension_min_m`` / ``leg_retraction_max_m``: range of e_i [m] (stroke -0.118/+0.166).
UNDULATIONS_BUDGET: dict[str, float] = {
    "rigid_tip_difference_m": 0.211,
    "difference_min_peak_m": 0.215,
    "tip_length_min_m": 1.2,
    "difference_slope_max": 0.20,
    "leg_slope_max": 0.20,
    "twist_slope_per_leg_max": 0.01 / 0.30,
    "leg_extension_min_m": -0.112,
    "leg_retraction_max_m": 0.15,
}


def undulation_profiles(x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The left and right track profiles ``(h_L(x), h_R(x))`` [m] of
    :func:`asymmetric_undulations` (sums of the plateaus of :data:`UNDULATIONS`)."""
    xs = np.asarray(x, dtype=float)
    out = []
    for side in ("left", "right"):
        h = np.zeros_like(xs)
        for c, top, ramp, a in UNDULATIONS[side]:
            h = h + a * _plateau(xs, c, top, ramp)
        out.append(h)
    return out[0], out[1]


def asymmetric_undulations(
    length: float = 8.2,
    width: float = 1.2,
    cell: float = 0.04,
    half_gauge: float = 0.15,
    start: float = -0.8,
    name: str | None = None,
) -> HeightfieldTerrain:
    """The fixed terrain of ``paper-sim-irregular`` (our stand-in for Fig. 9, Section 5.2).

    The vehicle drives along world +x from x = 0 (heading 0). The left wheels (y = +half_gauge)
    see ``h_L(x)``, the right wheels ``h_R(x)`` (:func:`undulation_profiles`, the table
    :data:`UNDULATIONS`); across the track the two are blended by a smoothstep exactly as in
    :func:`asymmetric_irregular` (each track sees its own profile, flat beyond the tracks).

    Design (fixed; Hylos defaults of ``model/data/hylos.toml``, speed v = 0.30 m/s; the
    numbers are those of the profiles, checked on the grid in ``tests/test_sim_terrain.py``):

    * *The rigid nominal posture tips over*: its side tip angle is 35.1 deg (force-angle
      margin m_s = 0 on a plane across the heading), a left-right difference
      ``d = h_L - h_R`` of 0.30 tan(35.1 deg) = 0.211 m over the 2 l_y = 0.30 m gauge. Here
      d = 0.22 m (36.3 deg) on x in [3.15, 3.95] and d >= 0.211 m on 1.49 m, longer than the
      0.60 m wheelbase: both axles stand on it for about 0.9 m (3 s). On the 0.04 m grid the
      tracks (y = +-0.15, between grid rows) see 98.6 % of it: 0.217 m (36.0 deg), on 1.37 m.
    * *Leg stroke*: with pitch 0, constant z_g and the nominal wheelbase (Eq. 28), a wheel
      centre (x = l_1 from its hip, |alpha| <= 50 deg, |beta + 90| <= 50 deg) reaches from
      0.118 m below to 0.166 m above its nominal height. Zero pitch and roll at constant z_g
      ask leg i for ``e_i = h_i - mean_j h_j`` (wheels at x +- 0.30 m): here e in
      [-0.110, +0.111] m, 7 % from the lower stop on the plateau.
    * *Leg speed*: the hip at 0.6 rad/s moves a wheel vertically at l_1 0.6 = 0.12 m/s at the
      nominal posture (0.048 m/s at full extension, where the knee limits). The largest demand
      ``v |de_i/dx|`` is 0.30 x 0.184 = 0.055 m/s (on the common bumps, where the legs are near
      nominal), under half of 0.12 m/s.
    * *Twist* (the leg-height mode ``(+1, -1, -1, +1)`` no posture change produces): only the
      load balancing of :mod:`hylos.control.load_balance` follows it, at most k_w = 0.01 m/s
      per leg (its default). The ramps of d are 2.6 m long so that the twist
      ``tau = h_FL - h_FR - h_RL + h_RR`` asks at most ``v |dtau/dx| / 4`` = 0.0096 m/s per leg
      (|tau| <= 0.086 m); faster twists leave a wheel in the air (measured with 1.5 m ramps).
    * *Roll lag*: the P loop of Eq. (24) with gain K lags a ground roll rate w by about w/K
      (+ the 10 Hz hold); |dd/dx| <= 0.18 is w <= 0.18 rad/s, a roll error of a few degrees at
      K = 2 /s. The paper's < 1 deg would need w < 2 deg/s, i.e. ramps of d over 5 m each.

    The features lie in x in [0.45, 6.60] m (the vehicle starts on flat ground at x = 0 with
    its wheels at x = +-0.30 m); the default grid covers [-0.8, 7.4] m.

    Parameters
    ----------
    length : grid length along x [m], starting at ``start``.
    width : grid width along y [m], centred on y = 0.
    cell : grid spacing [m].
    half_gauge : lateral position of the wheel tracks [m] (Hylos: l_y = 0.15).
    """
    if not (math.isfinite(half_gauge) and 0 < half_gauge < width / 2):
        raise InvalidParameterError(
            f"half_gauge = {half_gauge!r} m must be in (0, width/2 = {width / 2})"
        )
    for label, value in (("length", length), ("cell", cell)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"{label} = {value!r}: need a finite number > 0 m")
    x, y = _track_grid(length, width, cell, start, "asymmetric_undulations")
    hl, hr = undulation_profiles(x)
    h = _blend_tracks(hl, hr, y, half_gauge)
    return HeightfieldTerrain(
        h,
        cell,
        (x[0], y[0]),
        name=name or "asymmetric undulations",
        description={
            "generator": "asymmetric_undulations",
            "half_gauge_m": half_gauge,
            "undulations": {k: [list(b) for b in v] for k, v in UNDULATIONS.items()},
        },
    )
