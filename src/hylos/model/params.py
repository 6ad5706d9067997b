"""Hylos parameters: one TOML file feeds both the closed-form and the MuJoCo model."""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources
from pathlib import Path

from hylos.errors import InvalidParameterError, ModelFileError


@dataclass(frozen=True)
class HylosParams:
    """Dimensions [m], masses [kg], limits [rad, rad/s] and friction of a Hylos-like vehicle.

    Leg order is FL, FR, RL, RR. Angles are radians here (degrees only in the TOML file).
    """

    l_x: float = 0.10
    l_y: float = 0.15
    l_1: float = 0.20
    l_2: float = 0.20
    r_w: float = 0.05
    wheel_width: float = 0.03
    platform_height: float = 0.06
    m_platform: float = 8.0
    m_link_1: float = 0.3
    m_link_2: float = 0.3
    m_wheel: float = 0.4
    alpha_min: float = math.radians(-50.0)
    alpha_max: float = math.radians(50.0)
    beta_min: float = math.radians(-140.0)
    beta_max: float = math.radians(-40.0)
    steering_min: float = math.radians(-100.0)
    steering_max: float = math.radians(100.0)
    leg_speed: float = 0.6
    steering_speed: float = 3.0
    wheel_speed: float = 30.0
    friction: float = 0.8
    name: str = "hylos"

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidParameterError(
                    f"Hylos parameter {f.name} = {value!r}: need a finite number"
                )
        positive = ["l_x", "l_y", "l_1", "l_2", "r_w", "wheel_width", "platform_height"]
        positive += ["m_platform", "m_link_1", "m_link_2", "m_wheel"]
        positive += ["leg_speed", "steering_speed", "wheel_speed"]
        for key in positive:
            if getattr(self, key) <= 0:
                raise InvalidParameterError(
                    f"Hylos parameter {key} = {getattr(self, key)!r}: must be > 0"
                )
        if self.friction < 0:
            raise InvalidParameterError(f"friction = {self.friction}: must be >= 0")
        for lo, hi in [("alpha_min", "alpha_max"), ("beta_min", "beta_max")]:
            if getattr(self, lo) >= getattr(self, hi):
                raise InvalidParameterError(f"{lo} must be below {hi}")
        if self.steering_min >= self.steering_max:
            raise InvalidParameterError("steering_min must be below steering_max")
        for joint, key, nominal in NOMINAL_JOINTS:
            lo, hi = getattr(self, f"{key}_min"), getattr(self, f"{key}_max")
            if not lo <= nominal <= hi:
                raise InvalidParameterError(
                    f"limits.{key} = [{math.degrees(lo):g}, {math.degrees(hi):g}] deg excludes "
                    f"the nominal {joint} angle {key} = {math.degrees(nominal):g} deg (the rigid "
                    "posture, Section 5); widen the range to include it"
                )

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return self.m_platform + 4 * (self.m_link_1 + self.m_link_2 + self.m_wheel)

    @property
    def x_nominal(self) -> float:
        """Nominal wheelbase x_n = l_x + l_1 [m] (Section 5)."""
        return self.l_x + self.l_1

    @property
    def z_nominal(self) -> float:
        """Nominal contact height -(l_2 + r_w) [m] below G (Section 5)."""
        return -(self.l_2 + self.r_w)

    def with_overrides(self, **kwargs: float) -> HylosParams:
        return replace(self, **kwargs)

    def to_dict(self) -> dict:
        return asdict(self)


#: the joints of the nominal posture (alpha = 0, beta = -pi/2, steering 0) that the limits must
#: contain: (joint, limits key, nominal angle [rad]).
NOMINAL_JOINTS = (
    ("hip", "alpha", 0.0),
    ("knee", "beta", -math.pi / 2),
    ("steering", "steering", 0.0),
)
#: plausibility bounds per TOML section (inclusive upper bound; lower bounds are checked by
#: HylosParams): lengths [m], masses [kg], speeds [rad/s], friction.
_UPPER = {"geometry": 100.0, "mass": 1.0e5, "limits": 1.0e4, "ground": 10.0}
#: [deg] joint limits within +-this.
_MAX_LIMIT_DEG = 360.0

_SECTIONS = {
    "geometry": {
        "l_x": "l_x",
        "l_y": "l_y",
        "l_1": "l_1",
        "l_2": "l_2",
        "r_w": "r_w",
        "wheel_width": "wheel_width",
        "platform_height": "platform_height",
    },
    "mass": {
        "platform": "m_platform",
        "link_1": "m_link_1",
        "link_2": "m_link_2",
        "wheel": "m_wheel",
    },
    "limits": {
        "leg_speed": "leg_speed",
        "steering_speed": "steering_speed",
        "wheel_speed": "wheel_speed",
    },
    "ground": {"friction": "friction"},
}
_RANGES = {
    "alpha": ("alpha_min", "alpha_max"),
    "beta": ("beta_min", "beta_max"),
    "steering": ("steering_min", "steering_max"),
}


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def params_from_dict(data: dict, source: str = "<dict>") -> HylosParams:
    """Build :class:`HylosParams` from the TOML layout (sections geometry, mass, limits, ground)."""
    kwargs: dict = {}
    if "name" in data:
        if not isinstance(data["name"], str):
            raise ModelFileError(f"{source}: name = {data['name']!r} must be a string")
        kwargs["name"] = data["name"]
    known_sections = set(_SECTIONS) | {"name"}
    for section in data:
        if section not in known_sections:
            raise ModelFileError(
                f"{source}: unknown section [{section}]; expected one of "
                f"{', '.join(sorted(_SECTIONS))}"
            )
    for section, mapping in _SECTIONS.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise ModelFileError(f"{source}: [{section}] must be a table")
        allowed = set(mapping) | (set(_RANGES) if section == "limits" else set())
        for key, value in table.items():
            if key not in allowed:
                raise ModelFileError(
                    f"{source}: unknown key {key!r} in [{section}]; expected one of "
                    f"{', '.join(sorted(allowed))}"
                )
            if key in _RANGES:
                if not (
                    isinstance(value, list)
                    and len(value) == 2
                    and all(_finite(v) and abs(v) <= _MAX_LIMIT_DEG for v in value)
                ):
                    raise ModelFileError(
                        f"{source}: limits.{key} = {value!r} must be [min_deg, max_deg], two "
                        f"finite numbers within +-{_MAX_LIMIT_DEG:g} deg"
                    )
                lo, hi = _RANGES[key]
                kwargs[lo], kwargs[hi] = (
                    math.radians(float(value[0])),
                    math.radians(float(value[1])),
                )
                continue
            if not _finite(value):
                raise ModelFileError(
                    f"{source}: {section}.{key} = {value!r} must be a number (finite, SI units)"
                )
            if value > _UPPER[section]:
                raise ModelFileError(
                    f"{source}: {section}.{key} = {value!r} is beyond the plausible "
                    f"{_UPPER[section]:g} (SI units: m, kg, rad/s)"
                )
            kwargs[mapping[key]] = float(value)
    try:
        return HylosParams(**kwargs)
    except InvalidParameterError as exc:
        raise ModelFileError(f"{source}: {exc}") from None


def load_params(path: str | Path | None = None) -> HylosParams:
    """Load Hylos parameters from a TOML file; ``None`` gives the built-in defaults."""
    if path is None:
        text = resources.files("hylos.model.data").joinpath("hylos.toml").read_text("utf-8")
        source = "built-in hylos.toml"
    else:
        p = Path(path)
        if not p.is_file():
            raise ModelFileError(f"parameter file {str(p)!r} does not exist")
        from hylos._textfiles import read_toml_text

        text = read_toml_text(p, ModelFileError)
        source = str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"{source}: not valid TOML ({exc})") from None
    return params_from_dict(data, source)
