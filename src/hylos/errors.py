"""The exception hierarchy of hylos.

Every error raised on purpose by the library derives from :class:`HylosError`, so a caller
(and the CLI) can tell a user error from a bug. Messages say what was wrong and what would be
right.
"""

from __future__ import annotations


class HylosError(Exception):
    """Root of every error hylos raises on purpose."""


class InvalidParameterError(HylosError, ValueError):
    """A number or option is out of its physical or documented range (e.g. slope >= 90 deg)."""


class UnknownRobotError(HylosError, KeyError):
    """A robot name that is neither built in nor an existing model file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ModelFileError(HylosError):
    """A robot model file (TOML, MJCF, URDF, sidecar) is missing, malformed or non-conforming."""


class NoPostureJointsError(InvalidParameterError):
    """The vehicle has no posture joint (skid-steer, rigid rover): nothing to optimise/control."""


class UnreachablePostureError(HylosError):
    """A posture lies outside the leg workspace; the message names the leg and the limit."""


class NoAdmissiblePostureError(UnreachablePostureError):
    """The optimiser found no posture meeting every constraint (the CLI exits with status 3)."""


class WheelsOffGroundError(HylosError):
    """The wheels cannot all touch the terrain in the requested configuration."""


class SingularConfigurationError(HylosError):
    """A matrix that must be inverted (L^t L, a leg Jacobian J_i*) is singular here."""


class SensorError(HylosError):
    """A sensor value is not finite or out of range; the controller refuses to act on it."""


class ScenarioError(HylosError):
    """A scenario file or terrain description is malformed."""


class SimulationError(HylosError):
    """A simulation diverged or could not continue."""


class ResourceLimitError(InvalidParameterError):
    """A request (grid, log, step count) would exceed a documented resource limit
    (:mod:`hylos.limits`); the message gives the estimate, the limit and what would fit."""


class OutputError(HylosError):
    """An output file or folder cannot be written (bad path, in use, exists without --force)."""


class CampaignError(HylosError):
    """A campaign file (``hylos sweep``) is malformed, or one of its variants is not valid."""
