"""Constant posture targets p*: the sub-optimal posture of Section 4.4 (Eq. 28) and a fixed one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hylos.control.inverse_velocity import platform_contacts
from hylos.control.tick_io import TargetInput
from hylos.model.vehicle import Vehicle
from hylos.posture.suboptimal import suboptimal_wheelbases
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G


def nominal_posture(vehicle: Vehicle) -> tuple[np.ndarray, float]:
    """(x_nominal (n,), z_g) of the nominal configuration on flat ground [m].

    For Hylos: x_n = +-(l_x + l_1) = +-0.30 m and z_g = -(l_2 + r_w) = -0.25 m (Section 5).
    """
    chain = vehicle.chain(vehicle.q_nominal)
    up = np.tile([0.0, 0.0, 1.0], (vehicle.n_legs, 1))
    c = platform_contacts(chain, vehicle.wheel_radius, up)
    return c.r[:, 0].copy(), float(c.r[:, 2].mean())


@dataclass
class SuboptimalTarget:
    """The sub-optimal posture of Section 4.4: roll 0, given pitch and z_g, Eq. (28) wheelbases.

    Parameters
    ----------
    x_nominal : (n,) algebraic nominal wheelbases [m] (front > 0, rear < 0).
    z_g : ground clearance [m] (negative).
    pitch : target pitch psi [rad] (0 levels the platform, as in the paper's experiments).
    use_measured_pitch : evaluate Eq. (28) at the measured pitch instead of the target pitch
        (balances the loads while the pitch is still converging).
    """

    x_nominal: np.ndarray
    z_g: float
    pitch: float = 0.0
    use_measured_pitch: bool = False
    name: str = "suboptimal"

    @classmethod
    def for_vehicle(
        cls, vehicle: Vehicle, z_g: float | None = None, pitch: float = 0.0, **kw
    ) -> SuboptimalTarget:
        """The paper's choice (Section 5): nominal wheelbases and clearance, zero pitch."""
        xn, zg = nominal_posture(vehicle)
        return cls(x_nominal=xn, z_g=zg if z_g is None else float(z_g), pitch=pitch, **kw)

    def __call__(self, inp: TargetInput) -> np.ndarray:
        batch = inp.p.shape[:-1]
        if not self.use_measured_pitch:  # constant: computed once per batch shape
            key = (batch, float(self.pitch), float(self.z_g), tuple(np.ravel(self.x_nominal)))
            cache = self.__dict__.get("_cache")
            if cache is None or cache[0] != key:
                cache = (key, self._compute(inp, batch, np.full(batch, self.pitch)))
                self.__dict__["_cache"] = cache
            return cache[1].copy()
        return self._compute(inp, batch, inp.pitch)

    def _compute(self, inp: TargetInput, batch: tuple, psi) -> np.ndarray:
        out = np.zeros(inp.p.shape)
        out[..., ROLL] = 0.0
        out[..., PITCH] = self.pitch
        out[..., Z_G] = self.z_g
        out[..., X_FIRST:] = suboptimal_wheelbases(self.x_nominal, np.full(batch, self.z_g), psi)
        return out


@dataclass
class FixedTarget:
    """A constant posture p* = (roll, pitch, z_g, x_1..n)."""

    p: np.ndarray
    name: str = "fixed"

    def __call__(self, inp: TargetInput) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.p, dtype=float), inp.p.shape).copy()
