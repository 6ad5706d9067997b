"""What :class:`~hylos.sim.mujoco.engine.MujocoSimulation` reads from MuJoCo's state: the
simulated sensors, the wheels' contacts and the true stability margin.

:class:`StateReadings` is a mixin of the simulation (it reads its ``model``, ``data``, ``map``,
``vehicle``, ``terrain``, ``config`` and the index arrays set in its ``__init__``):

- :meth:`~StateReadings.measure`: the two-axis inclinometer (noise, bias, faults), the joint
  encoders (optionally quantised) and the wheel loads along the platform's z axis;
- the wheels' terrain normals (cached within a tick), MuJoCo's contact normals (the truth the
  controller's normals are measured against), the disk-terrain contact points (paper slip 7)
  and their gaps, as the log records them;
- :meth:`~StateReadings.true_margin`: m_s (Eq. 10) from the true contact points and centre of
  mass, the online safety check's (compiled :func:`hylos.sim.margin_jit.margin_kernel`).

Units: m, rad, N; world frame unless said.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.sim.margin_jit import margin_kernel
from hylos.sim.mujoco.controllers import Measurement


class StateReadings:
    """Sensor, contact and margin readings of a :class:`~hylos.sim.mujoco.engine.MujocoSimulation`
    at its current state (a mixin: see the module docstring)."""

    def wheel_terrain_normals(self) -> np.ndarray:
        """(n, 3) world terrain normals below the wheel centres at the current state, read-only
        (cached on the wheel positions: the adapter's known normals and the safety check share
        them within a tick)."""
        xy = self.data.xpos[self.map.wheel_bodies][:, :2]
        key = (self._resets, xy.tobytes())
        if self._normals_key != key:
            n = np.array(self.terrain.normal(xy), dtype=float)
            n.setflags(write=False)
            self._normals, self._normals_key = n, key
        return self._normals

    def wheel_contact_normals(self) -> np.ndarray:
        """(n, 3) world unit normals of MuJoCo's contacts on each wheel's collision geom (the
        first contact found, pointing away from the ground), NaN rows for a wheel without a
        contact: the truth the controller's normals are measured against."""
        d = self.data
        out = np.full((len(self.map.wheel_bodies), 3), np.nan)
        if d.ncon == 0:
            return out
        geoms = d.contact.geom[: d.ncon]
        frames = d.contact.frame[: d.ncon, :3]  # the normal, from geom 0 towards geom 1
        for i, g in enumerate(self.map.wheel_geoms):
            for side, sign in ((0, -1.0), (1, 1.0)):
                hit = np.flatnonzero(geoms[:, side] == g)
                if hit.size:
                    out[i] = sign * frames[hit[0]]  # away from the other geom: the ground's
                    break
        return out

    def wheel_gaps(self) -> np.ndarray:
        """(n,) distance [m] of each wheel's contact point (disk-terrain, as the log's) from the
        terrain along its normal at the current state (negative: into the ground)."""
        wb = self.map.wheel_bodies
        pts, n = self._contact_points(self.data.xpos[wb], self.data.xmat[wb])
        h = np.asarray(self.terrain.height(pts[:, :2]), dtype=float)
        return n[:, 2] * (pts[:, 2] - h)

    def _up_platform(self) -> np.ndarray:
        R = self.data.xmat[self.map.platform_body].reshape(3, 3)
        g = self.model.opt.gravity
        return -(R.T @ g) / np.linalg.norm(g)

    def _encoders(self) -> np.ndarray:
        q = np.zeros(self.vehicle.joint_roles.shape)
        q[self._valid] = self.data.qpos[self._qpos_valid]
        res = self.config.sensors.encoder_resolution
        if res > 0:
            q = np.round(q / res) * res
        return q

    def measure(
        self,
        t: float,
        speed: float,
        faults_on: bool,
        contact_force: np.ndarray | None = None,
    ) -> Measurement:
        """Simulated sensors: inclinometer (noise, bias, faults), encoders and wheel loads.

        ``contact_force`` : (3 n,) the contact sensors' world-frame forces to read (e.g. their
        average over the control period, :class:`SensorConfig` ``wheel_load_filter``); None:
        the instantaneous values. The load is the force of the ground on each wheel along the
        platform's current z axis [N].
        """
        s, f = self.config.sensors, self.config.faults
        d = self.data
        R = d.xmat[self.map.platform_body]
        r_ = R.tolist()
        g_ = self.model.opt.gravity.tolist()
        gn = math.sqrt(g_[0] * g_[0] + g_[1] * g_[1] + g_[2] * g_[2])
        u0 = -(r_[0] * g_[0] + r_[3] * g_[1] + r_[6] * g_[2]) / gn  # up = -R^T g / |g|
        u1 = -(r_[1] * g_[0] + r_[4] * g_[1] + r_[7] * g_[2]) / gn
        u2 = -(r_[2] * g_[0] + r_[5] * g_[1] + r_[8] * g_[2]) / gn
        roll = math.atan2(u1, u2)  # attitude_from_up in plain floats
        pitch = math.atan2(-u0, math.hypot(u1, u2))
        noise = s.inclinometer_noise + (f.inclinometer_noise if faults_on else 0.0)
        b0, b1 = s.inclinometer_bias
        if faults_on:
            b0, b1 = b0 + f.inclinometer_bias[0], b1 + f.inclinometer_bias[1]
        e0 = e1 = 0.0
        if noise > 0:
            e0, e1 = (self.rng.standard_normal(2) * noise).tolist()
        zp = R[2::3]  # platform z axis in world: the third column of R
        raw = d.sensordata[self._force_idx] if contact_force is None else contact_force
        load = -(np.asarray(raw).reshape(-1, 3) @ zp)
        return Measurement(
            t=t,
            roll=float(roll + b0 + e0),
            pitch=float(pitch + b1 + e1),
            q=self._encoders(),
            speed=speed,
            wheel_load=load,
        )

    def true_margin(self) -> float:
        """m_s (Eq. 10, force-angle) from MuJoCo's state: true contact points, COM, gravity.

        A lean version of :func:`hylos.criteria.stability.tipover_angles` for one state (the
        online safety check runs it at the control rate): the compiled
        :func:`hylos.sim.margin_jit.margin_kernel` (interpreted without numba);
        the log's margin uses the library function itself (tested equal).
        """
        kernel = self._margin_kernel if self._margin_kernel is not None else margin_kernel
        return float(kernel(*self._margin_inputs()))

    def _true_margin_floats(self) -> float:
        """:meth:`true_margin` interpreted (the compiled kernel's reference)."""
        return float(margin_kernel(*self._margin_inputs()))

    def _margin_inputs(self) -> tuple:
        """:func:`~hylos.sim.margin_jit.margin_kernel`'s arguments at the current state."""
        d = self.data
        return (
            d.xpos,
            d.xmat,
            self.map.wheel_bodies,
            self._wheel_axis_local,
            self.wheel_terrain_normals(),
            self._wheel_radius,
            d.subtree_com[self.map.root_body],
            self.model.opt.gravity,
            self._cycle,
            self._cycle_next,
        )

    def _wheel_axes_world(self, xmat: np.ndarray) -> np.ndarray:
        """(..., n, 3) wheel spin axes in world from the wheel bodies' orientations."""
        wj = self._wheel_axis_local
        R = xmat.reshape(xmat.shape[:-1] + (3, 3))
        return np.einsum("...ij,...j->...i", R, wj)

    @property
    def _wheel_axis_local(self) -> np.ndarray:
        if not hasattr(self, "_axis_local"):
            m = self.model
            axes = []
            for b in self.map.wheel_bodies:
                j = [k for k in range(m.njnt) if m.jnt_bodyid[k] == b][0]
                axes.append(m.jnt_axis[j])
            self._axis_local = np.array(axes)
        return self._axis_local

    def _contact_points(self, centre: np.ndarray, xmat: np.ndarray) -> tuple[np.ndarray, ...]:
        """Disk-terrain contact (paper slip 7) below each wheel: (points, normals)."""
        n = self.terrain.normal(centre[..., :2])
        sigma = self._wheel_axes_world(xmat)
        u = n - np.sum(n * sigma, axis=-1, keepdims=True) * sigma
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        return centre - self.vehicle.wheel_radius[:, None] * u, n
