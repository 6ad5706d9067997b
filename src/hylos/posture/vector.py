"""The posture vector p = (phi, psi, z_g, x_1, ..., x_n), Eq. (15).

- phi, psi: platform roll and pitch [rad] (Z-Y-X angles, world-referenced);
- z_g: the platform origin's height relative to the ground, defined as the mean of the contact
  heights z_i = r_i . z in the platform frame (Section 4.1; negative: contacts are below G) [m];
- x_i: the wheelbase coordinate of each contact, x_i = r_i . x in the platform frame [m]
  (algebraic: positive for front wheels, negative for rear ones).

Arrays have shape (..., 3 + n_legs); index with the constants below.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.kinetostatics.contact import ContactGeometry

ROLL, PITCH, Z_G = 0, 1, 2
X_FIRST = 3  #: p[..., X_FIRST + i] is x_i


def posture_from_contacts(
    roll: npt.ArrayLike, pitch: npt.ArrayLike, contact: ContactGeometry
) -> np.ndarray:
    """p of Eq. (15) from the platform attitude and the contact geometry."""
    r = contact.r
    roll = np.asarray(roll, dtype=float)
    pitch = np.asarray(pitch, dtype=float)
    z_g = r[..., 2].mean(axis=-1)
    head = np.stack(np.broadcast_arrays(roll, pitch, z_g), axis=-1)
    return np.concatenate([head, r[..., 0]], axis=-1)


def posture_names(leg_names: tuple[str, ...]) -> tuple[str, ...]:
    """Labels of p's components, e.g. ('roll', 'pitch', 'z_g', 'x_FL', ...)."""
    return ("roll", "pitch", "z_g") + tuple(f"x_{leg}" for leg in leg_names)
