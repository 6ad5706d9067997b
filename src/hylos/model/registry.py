"""Built-in robots and the one entry point that turns a name or a file into a :class:`Vehicle`.

Built-in robots:

* ``hylos`` — the paper's robot, from the parameter file ``model/data/hylos.toml``; backend
  ``"closed-form"`` (fast, Appendix B) or ``"mujoco"`` (the generic backend on
  :func:`~hylos.model.mjcf_hylos.hylos_mjcf`); the two agree to 1e-9.
* ``quadruped`` — a 20 kg wheeled quadruped, ``model/data/quadruped.xml`` (hip abduction, hip
  flexion, knee, wheel per leg; MuJoCo backend only), read by the naming rules of
  ``docs/vehicle-files.md``.

Besides the names, :func:`get_vehicle` accepts a path to an MJCF (``.xml``) or URDF (``.urdf``)
file (loaded by :func:`~hylos.model.loader.load_vehicle_file`) or to a Hylos parameter file
(``.toml``, the layout of ``hylos.toml``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from hylos.errors import InvalidParameterError, UnknownRobotError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import load_params
from hylos.model.vehicle import Vehicle

#: backends accepted by :func:`get_vehicle`.
BACKENDS = ("closed-form", "mujoco")
_BUILTIN = ("hylos", "quadruped")
_PARAM_SUFFIXES = (".toml",)


def builtin_robot_names() -> list[str]:
    """Names of the built-in robots (``["hylos", "quadruped"]``)."""
    return list(_BUILTIN)


def _unknown(name: str) -> UnknownRobotError:
    return UnknownRobotError(
        f"unknown robot {name!r}: built-in robots are {', '.join(_BUILTIN)}; a path to an "
        "existing MJCF (.xml), URDF (.urdf) or Hylos parameter (.toml) file is also accepted"
    )


def load_vehicle_file(path):
    """:func:`hylos.model.loader.load_vehicle_file` (MuJoCo imported on first use only: naming
    the closed-form Hylos needs none of it)."""
    from hylos.model.loader import load_vehicle_file as load

    return load(path)


def hylos_mjcf(params) -> str:
    """:func:`hylos.model.mjcf_hylos.hylos_mjcf` (imported on first use)."""
    from hylos.model.mjcf_hylos import hylos_mjcf as mjcf

    return mjcf(params)


def hylos_mujoco_vehicle(params):
    """:func:`hylos.model.mjcf_hylos.hylos_mujoco_vehicle` (imported on first use)."""
    from hylos.model.mjcf_hylos import hylos_mujoco_vehicle as vehicle

    return vehicle(params)


def _load_quadruped() -> Vehicle:
    ref = resources.files("hylos.model.data").joinpath("quadruped.xml")
    with resources.as_file(ref) as path:
        return load_vehicle_file(path)


def _resolve(name_or_path: str | Path) -> tuple[str, Path | None]:
    """("hylos" | "quadruped" | "model" | "params", path) or :class:`UnknownRobotError`."""
    text = str(name_or_path)
    if text.lower() in _BUILTIN and not isinstance(name_or_path, Path):
        return text.lower(), None
    from hylos.model.loader import MJCF_SUFFIXES, URDF_SUFFIXES

    path = Path(name_or_path)
    suffix = path.suffix.lower()
    if path.is_file() and suffix in MJCF_SUFFIXES + URDF_SUFFIXES:
        return "model", path
    if path.is_file() and suffix in _PARAM_SUFFIXES:
        return "params", path
    if path.is_file() and suffix == ".xacro":
        raise UnknownRobotError(
            f"{text!r} is a xacro file: expand it to a plain URDF first (ROS 2: `xacro "
            f"{path.name} > {path.name.removesuffix('.xacro').removesuffix('.urdf')}.urdf`, "
            "ROS 1: `rosrun xacro xacro ...`), then pass the .urdf"
        )
    raise _unknown(text)


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise InvalidParameterError(
            f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}"
        )


def get_vehicle(name_or_path: str | Path, backend: str = "closed-form") -> Vehicle:
    """The vehicle named ``name_or_path`` (built-in name or model/parameter file).

    Parameters
    ----------
    name_or_path : str or Path
        ``"hylos"``, ``"quadruped"`` (case-insensitive), or a path to an existing ``.xml``
        (MJCF), ``.urdf`` (URDF) or ``.toml`` (Hylos parameters) file.
    backend : {"closed-form", "mujoco"}
        Kinematics backend for Hylos (built-in or from a ``.toml``). Vehicles that have no closed
        form (the quadruped, any MJCF/URDF file) always use MuJoCo, whatever this says; check
        ``vehicle.backend``.

    Raises
    ------
    UnknownRobotError
        Neither a built-in name nor an existing file with one of those extensions.
    InvalidParameterError
        Unknown backend.
    ModelFileError
        The file exists but is malformed or does not follow ``docs/vehicle-files.md``.
    """
    _check_backend(backend)
    kind, path = _resolve(name_or_path)
    if kind == "hylos":
        params = load_params()
    elif kind == "params":
        params = load_params(path)
    elif kind == "quadruped":
        return _load_quadruped()
    else:
        assert path is not None
        return load_vehicle_file(path)
    if backend == "mujoco":
        return hylos_mujoco_vehicle(params)
    return HylosClosedForm(params)


def vehicle_mjcf(name_or_path: str | Path) -> str:
    """The MJCF text of a vehicle, ready to write to a file or compile with MuJoCo.

    Hylos (built-in or ``.toml``) is generated by :func:`~hylos.model.mjcf_hylos.hylos_mjcf`;
    the quadruped is its data file; an MJCF/URDF file is loaded (and validated) and exported
    with ``MjSpec.to_xml`` when it was modified (URDF, or a free joint added), else as written.
    """
    kind, path = _resolve(name_or_path)
    if kind == "hylos":
        return hylos_mjcf(load_params())
    if kind == "params":
        return hylos_mjcf(load_params(path))
    if kind == "quadruped":
        return resources.files("hylos.model.data").joinpath("quadruped.xml").read_text()
    assert path is not None
    vehicle = load_vehicle_file(path)
    assert vehicle.xml is not None
    return vehicle.xml
