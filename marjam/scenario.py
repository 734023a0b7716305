"""Scenario files: typed, frozen configuration and its loader (SPEC 10).

A scenario is a tree of frozen dataclasses whose defaults are the SPEC's
values, so a YAML file need only say what differs. The loader is generic: it
walks the dataclass fields and their type hints, fills missing keys from the
defaults, refuses unknown keys, wrong types, non-finite numbers and values
outside each field's bounds (declared next to the field), then runs a short
list of cross-field checks (boxes, starts, bands). Every refusal is a
`ScenarioError` of the form ``<file>: <key.path>: <value>: <reason>``.

This is the edge of the data flow: everything downstream trusts a `Scenario`.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import numbers
import operator
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from functools import cache
from pathlib import Path
from types import UnionType
from typing import Any, Literal, NoReturn, Union, get_args, get_origin, get_type_hints

from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError

__all__ = [
    "EVE_PATTERNS",
    "SHIPPED_DIR",
    "Area",
    "Box",
    "ChannelConfig",
    "ConstraintConfig",
    "EveConfig",
    "ObservationConfig",
    "PropulsionConfig",
    "RewardConfig",
    "Scenario",
    "ScenarioError",
    "SeaState",
    "TimeConfig",
    "U2VConfig",
    "UAVAgentConfig",
    "UAVConfig",
    "VesselConfig",
    "describe",
    "load_scenario",
    "load_scenario_file",
    "scenario_from_dict",
    "shipped_scenarios",
]


def _shipped_dir() -> Path:
    resource = importlib.resources.files("marjam") / "scenarios"
    # An installed wheel is unpacked on disk, so this is a real Path; the
    # fallback covers a namespace-package checkout.
    return resource if isinstance(resource, Path) else Path(__file__).resolve().parent / "scenarios"


SHIPPED_DIR: Path = _shipped_dir()
"""Folder of the scenarios shipped inside the package (`marjam/scenarios/*.yaml`)."""

EvePattern = Literal["approach", "retreat", "random_walk", "static", "waypoints"]
EVE_PATTERNS: tuple[str, ...] = get_args(EvePattern)
"""Eve motion patterns (SPEC 6): what the Gauss-Markov heading mean points at."""

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded: ``<file>: <key.path>: <value>: <reason>``."""


def _field(default: Any, **checks: Any) -> Any:
    """A dataclass field with a default and bounds the loader enforces.

    Checks: ``ge``, ``gt``, ``le``, ``lt`` (numbers), ``nonempty`` (strings
    and lists), ``item_default`` (the defaults an item of a list fills its
    missing keys from), ``yaml=False`` (not a file key).
    """
    return field(default=default, metadata=checks, compare=checks.get("yaml", True))


# --------------------------------------------------------------------------
# The configuration tree
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the ENU world frame, metres (C1, C3)."""

    min: Vec3
    """Lower corner `[x, y, z]`, m."""
    max: Vec3
    """Upper corner `[x, y, z]`, m."""


@dataclass(frozen=True)
class Area:
    """A horizontal rectangle an Eve keeps to, metres."""

    min: Vec2 = (0.0, 0.0)
    """Lower corner `[x, y]`, m."""
    max: Vec2 = (500.0, 600.0)
    """Upper corner `[x, y]`, m."""


@dataclass(frozen=True)
class TimeConfig:
    """The episode clock (SPEC 1)."""

    slots: int = _field(100, ge=1)
    """Number of slots `N`; an episode is truncated after slot `N`."""
    slot_s: float = _field(1.0, gt=0)
    """Slot length, s."""


@dataclass(frozen=True)
class U2VConfig:
    """UAV-to-vessel path loss and fading (III-C)."""

    ref_distance_m: float = _field(2600.0, gt=0)
    """Reference distance `d_r`, m."""
    exponent_index: float = _field(1.5, ge=0)
    """Path-loss index `I_r`."""
    offset_db: float = 116.7
    """Path-loss offset `P_d`, dB."""
    shadowing_std_db: float = _field(2.0, ge=0)
    """Log-normal shadowing standard deviation, dB; 0 disables shadowing."""
    rician_k: float = _field(31.3, ge=0)
    """Rician factor `K` (linear)."""
    small_scale_fading: bool = True
    """Draw the Rician small-scale term; off gives `|C|^2 = beta` exactly."""


@dataclass(frozen=True)
class ChannelConfig:
    """Radio parameters (III-C, Table)."""

    carrier_hz: float = _field(2.4e9, gt=0)
    """Carrier frequency `f`, Hz (U2U free-space loss)."""
    noise_dbm: float = -107.0
    """Noise power `sigma^2`, dBm."""
    antenna_gain_dbi: float = 8.0
    """Antenna gain `G_A = G_B`, dBi."""
    u2v: U2VConfig = U2VConfig()
    """UAV-to-vessel channel."""


@dataclass(frozen=True)
class ConstraintConfig:
    """Hard constraints C5-C8 and the Eve security distance (IV)."""

    p_min_mw: float = _field(0.0, ge=0)
    """Lowest transmit power an action maps to, mW."""
    p_max_mw: float = _field(4.0, ge=0)
    """Highest transmit power an action maps to, mW.  At the defaults N * P_max = P_total, so the
    per-slot range alone keeps the episode's budget (paper V-A); above that the budget binds."""
    p_total_mw: float = _field(400.0, ge=0)
    """Power budget per UAV over the episode (sum of slot powers), mW (C6, C7)."""
    r_min: float = _field(0.0014, ge=0)
    """Minimum MU rate `R_min`, bit/s/Hz (C5)."""
    interference_max_dbm: float = -74.0
    """Most jammer power allowed at the MU `I_0`, dBm (C8)."""
    eve_min_distance_to_alice_m: float = _field(30.0, ge=0)
    """No Eve comes closer than this to Alice, m."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights and scales (V-A): `r = w1 mu1 C_s - w2 mu2 E - mu3 W1 - mu4 W2`."""

    w_secrecy: float = _field(0.6, ge=0)
    """`w1`, weight of the secrecy rate."""
    w_energy: float = _field(0.4, ge=0)
    """`w2`, weight of the propulsion energy."""
    mu_secrecy: float = _field(1.0, ge=0)
    """`mu1`, scale of the secrecy rate, per bit/s/Hz."""
    mu_energy: float = _field(1.0e-3, ge=0)
    """`mu2`, scale of the energy, per J."""
    mu_rate_penalty: float = _field(10.0, ge=0)
    """`mu3`, scale of the MU-rate penalty `W1`."""
    mu_interference_penalty: float = _field(1.0, ge=0)
    """`mu4`, scale of the interference penalty `W2`, per dB."""


@dataclass(frozen=True)
class PropulsionConfig:
    """Rotary-wing propulsion power model (III-D; Zeng, Xu & Zhang 2019)."""

    blade_profile_w: float = _field(79.86, ge=0)
    """Blade profile power in hover `P0`, W."""
    induced_w: float = _field(88.63, ge=0)
    """Induced power in hover `Pi`, W."""
    tip_speed_mps: float = _field(120.0, gt=0)
    """Rotor blade tip speed `U_tip`, m/s."""
    induced_velocity_mps: float = _field(4.03, gt=0)
    """Mean rotor induced velocity in hover `v0`, m/s."""
    fuselage_drag_ratio: float = _field(0.6, ge=0)
    """Fuselage drag ratio `d0`."""
    air_density_kgpm3: float = _field(1.225, ge=0)
    """Air density `rho`, kg/m^3."""
    rotor_solidity: float = _field(0.05, ge=0)
    """Rotor solidity `s`."""
    rotor_area_m2: float = _field(0.503, ge=0)
    """Rotor disc area `A`, m^2."""


@dataclass(frozen=True)
class UAVConfig:
    """Airframe shared by Alice and the jammers (SPEC 2, 4)."""

    mass_kg: float = _field(2.0, ge=0)
    """UAV mass `m`, kg."""
    max_speed_h_mps: float = _field(20.0, ge=0)
    """Horizontal speed limit `v_h_max`, m/s."""
    max_speed_v_mps: float = _field(5.0, ge=0)
    """Vertical speed limit `v_v_max`, m/s."""
    propulsion: PropulsionConfig = PropulsionConfig()
    """Propulsion power model."""


@dataclass(frozen=True)
class UAVAgentConfig:
    """Where one controlled UAV may fly and where it starts."""

    box: Box
    """Flight box (C1, C3)."""
    start: Literal["random"] | Vec3 = "random"
    """`"random"` (uniform in the box, from the episode seed) or a point in the box, m."""


ALICE_BOX = Box(min=(100.0, 100.0, 50.0), max=(200.0, 200.0, 70.0))
"""The paper's Alice box, m."""
JAMMER_BOX = Box(min=(200.0, 400.0, 50.0), max=(300.0, 500.0, 70.0))
"""The paper's Bob (jammer) box, m: what a jammer listed without a box gets."""
_JAMMER = UAVAgentConfig(box=JAMMER_BOX)


@dataclass(frozen=True)
class SeaState:
    """Strength of the random wind, current and wave disturbances on the vessel (III-B)."""

    wind_speed_mps: float = _field(5.0, ge=0)
    """Mean wind speed, m/s."""
    current_speed_mps: float = _field(0.3, ge=0)
    """Sea current speed, m/s."""
    wave_height_m: float = _field(0.5, ge=0)
    """Significant wave height, m."""
    wave_period_s: float = _field(6.0, gt=0)
    """Peak wave period, s."""


@dataclass(frozen=True)
class VesselConfig:
    """The marine user (MU): a 6-DOF vessel following a route (III-B)."""

    start: Vec3 = (150.0, 300.0, 0.0)
    """Position at slot 0, m."""
    route: tuple[Vec2, ...] = _field(((150.0, 300.0), (250.0, 300.0)), nonempty=True)
    """Waypoints `[x, y]` the thrust controller follows, m."""
    surge_speed_mps: float = _field(1.0, ge=0)
    """Target surge speed, m/s."""
    max_yaw_rate_rps: float = _field(0.5, ge=0)
    """Yaw-rate limit, rad/s."""
    mass_kg: float = _field(100.0, gt=0)
    """Vessel mass, kg."""
    inertia_h_kgm2: float = _field(300.0, gt=0)
    """Horizontal (roll/pitch) moment of inertia, kg m^2."""
    inertia_v_kgm2: float = _field(150.0, gt=0)
    """Vertical (yaw) moment of inertia, kg m^2."""
    sea_state: SeaState = SeaState()
    """Disturbance strengths."""
    bank_size: int = _field(128, ge=0)
    """Pre-integrated trajectories per scenario; 0 integrates a fresh one every episode."""


@dataclass(frozen=True)
class EveConfig:
    """One eavesdropping UAV moved by a Gauss-Markov random walk (SPEC 6)."""

    pattern: EvePattern = "approach"
    """What the heading mean points at: one of `EVE_PATTERNS`."""
    start: Vec3 = (240.0, 440.0, 60.0)
    """Position at slot 0, m; inside `area` and the altitude band."""
    speed_mps: float = _field(1.5, ge=0)
    """Asymptotic mean speed `xi`, m/s."""
    speed_std_mps: float = _field(0.3, ge=0)
    """Speed noise `sigma_g`, m/s."""
    heading_std_rad: float = _field(0.3, ge=0)
    """Heading noise `sigma_g`, rad."""
    memory: float = _field(0.8, gt=0, lt=1)
    """Memory level `l_g` in (0, 1)."""
    heading_rad: Literal["random"] | float = "random"
    """Mean heading for `random_walk`, rad from +x counter-clockwise, or `"random"` (drawn per episode)."""
    altitude_m: Vec2 = (50.0, 70.0)
    """Altitude band `[lo, hi]`, m."""
    altitude_std_m: float = _field(0.5, ge=0)
    """Step of the bounded altitude random walk, m."""
    area: Area = Area()
    """Horizontal area the Eve keeps to."""
    waypoints: tuple[Vec2, ...] = ()
    """Waypoints `[x, y]` for the `waypoints` pattern, m."""


@dataclass(frozen=True)
class ObservationConfig:
    """Partial observation of the Eves (SPEC 6)."""

    eve_detect_prob: float = _field(0.8, ge=0, le=1)
    """Probability that an Eve's position is observed in a slot."""
    eve_position_noise_m: float = _field(1.0, ge=0)
    """Standard deviation of the observation noise, per axis, m."""
    history: int = _field(10, ge=1)
    """Observations `Z` of each Eve kept in the raw observation."""


@dataclass(frozen=True)
class Scenario:
    """One validated scenario: what a YAML file describes (SPEC 10)."""

    name: str = _field("custom", nonempty=True)
    """Scenario name, reported in results."""
    seed: int = _field(0, ge=0)
    """Base seed; the constructor's and `reset`'s seeds win over it."""
    jamming: bool = True
    """`false` is the non-jamming baseline: the jammers neither fly nor transmit."""
    time: TimeConfig = TimeConfig()
    """Episode clock."""
    channel: ChannelConfig = ChannelConfig()
    """Radio parameters."""
    constraints: ConstraintConfig = ConstraintConfig()
    """Power and security constraints."""
    reward: RewardConfig = RewardConfig()
    """Reward weights and scales."""
    uav: UAVConfig = UAVConfig()
    """Airframe of every controlled UAV."""
    alice: UAVAgentConfig = UAVAgentConfig(box=ALICE_BOX)
    """The relay UAV."""
    bobs: tuple[UAVAgentConfig, ...] = _field((_JAMMER,), nonempty=True, item_default=_JAMMER)
    """The jammers `bob_0 ... bob_{J-1}`; a listed jammer without a box gets `JAMMER_BOX`."""
    vessel: VesselConfig = VesselConfig()
    """The marine user."""
    eves: tuple[EveConfig, ...] = _field((EveConfig(),), nonempty=True, item_default=EveConfig())
    """The eavesdroppers `eve_0 ... eve_{M-1}`."""
    observation: ObservationConfig = ObservationConfig()
    """Partial observation of the Eves."""
    source: str = _field("<dict>", yaml=False)
    """Where the scenario was loaded from (not a file key; ignored by `==`)."""

    @property
    def n_jammers(self) -> int:
        """Jammers that take part: `J`, or 0 with jamming off."""
        return len(self.bobs) if self.jamming else 0

    @property
    def n_eves(self) -> int:
        """Number of Eves `M`."""
        return len(self.eves)

    @property
    def full_power_slots(self) -> float:
        """Slots of full power (`P_max`) the episode budget `P_total` pays for (inf when P_max is 0)."""
        c = self.constraints
        return c.p_total_mw / c.p_max_mw if c.p_max_mw > 0 else math.inf

    @property
    def budget_binds(self) -> bool:
        """True when N * P_max > P_total: full power every slot would run out of budget, so power
        must be paced over the episode (the shipped `budget` scenario); False at the paper's defaults."""
        return self.full_power_slots < self.time.slots

    def with_weights(self, w_secrecy: float, w_energy: float) -> Scenario:
        """This scenario with the reward weights `w1`, `w2` replaced (the CLI's `--weights`)."""
        given = {"w_secrecy": w_secrecy, "w_energy": w_energy}
        reward = _parse(RewardConfig, given, self.reward, "reward", "weights")
        return dataclasses.replace(self, reward=reward)

    def to_dict(self) -> dict[str, Any]:
        """Every file key as plain YAML-able data (tuples become lists; `source` is left out)."""
        return _plain(self)


# --------------------------------------------------------------------------
# Cross-field checks: each yields (key relative to the object, value, reason)
# --------------------------------------------------------------------------

Problems = Iterator[tuple[str, Any, str]]


def _corner_problems(lo: tuple[float, ...], hi: tuple[float, ...]) -> Problems:
    for axis, (a, b) in enumerate(zip(lo, hi)):
        if a > b:
            yield "min", list(lo), f"min exceeds max {list(hi)} on axis {'xyz'[axis]}"
            return


def _box_problems(box: Box) -> Problems:
    yield from _corner_problems(box.min, box.max)


def _area_problems(area: Area) -> Problems:
    yield from _corner_problems(area.min, area.max)


def _inside(point: tuple[float, ...], lo: tuple[float, ...], hi: tuple[float, ...]) -> bool:
    return all(a <= p <= b for p, a, b in zip(point, lo, hi))


def _agent_problems(agent: UAVAgentConfig) -> Problems:
    box = agent.box
    if agent.start != "random" and not _inside(agent.start, box.min, box.max):
        yield "start", list(agent.start), f"outside its box {list(box.min)} to {list(box.max)}"


def _constraint_problems(c: ConstraintConfig) -> Problems:
    if c.p_max_mw < c.p_min_mw:
        yield "p_max_mw", c.p_max_mw, f"below p_min_mw = {c.p_min_mw} mW"


def _eve_problems(eve: EveConfig) -> Problems:
    lo, hi = eve.altitude_m
    area = eve.area
    if lo > hi:
        yield "altitude_m", list(eve.altitude_m), "altitude band [lo, hi] has lo > hi"
    elif not _inside(eve.start[:2], area.min, area.max):
        yield "start", list(eve.start), f"outside its area {list(area.min)} to {list(area.max)}"
    elif not lo <= eve.start[2] <= hi:
        yield "start", list(eve.start), f"altitude outside its band {list(eve.altitude_m)} m"
    if eve.pattern == "waypoints" and not eve.waypoints:
        yield "waypoints", [], "the waypoints pattern needs at least one waypoint"
    for i, point in enumerate(eve.waypoints):
        if not _inside(point, area.min, area.max):
            yield f"waypoints[{i}]", list(point), f"outside its area {list(area.min)} to {list(area.max)}"


def _vessel_problems(vessel: VesselConfig) -> Problems:
    from .vessel import HULL  # the autopilot's acceptance radius

    start = vessel.start[:2]
    if all(math.dist(start, point) < HULL.acceptance_radius_m for point in vessel.route):
        yield "route", [list(p) for p in vessel.route], (
            f"needs a waypoint at least {HULL.acceptance_radius_m} m from the start {list(start)} "
            "(to keep the vessel in place, set surge_speed_mps: 0)")


_CROSS_CHECKS = {
    Box: _box_problems,
    VesselConfig: _vessel_problems,
    Area: _area_problems,
    UAVAgentConfig: _agent_problems,
    ConstraintConfig: _constraint_problems,
    EveConfig: _eve_problems,
}


# --------------------------------------------------------------------------
# The generic parser: plain data + type hint + defaults -> typed value
# --------------------------------------------------------------------------


def _fail(source: str, path: str, value: Any, reason: str) -> NoReturn:
    shown = repr(value)
    if len(shown) > 80:
        shown = shown[:77] + "..."
    raise ScenarioError(f"{source}: {path or '(top level)'}: {shown}: {reason}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


@cache
def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_list(value: Any) -> bool:
    return isinstance(value, (list, tuple))


def _is_variadic(tp: Any) -> bool:
    args = get_args(tp)
    return get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis


def _noun(tp: Any, plural: bool = False) -> str:
    """How an error names the type: `a number`, `a list of 3 numbers`, ..."""
    if tp in (float, int, str, bool) or is_dataclass(tp):
        one, many = {
            float: ("a number", "numbers"),
            int: ("an integer", "integers"),
            str: ("a string", "strings"),
            bool: ("true or false", "booleans"),
        }.get(tp, ("a mapping", "mappings"))
        return many if plural else one
    origin, args = get_origin(tp), get_args(tp)
    if origin is Literal:
        return " or ".join(repr(a) for a in args) if len(args) <= 2 else "one of " + ", ".join(map(repr, args))
    if origin is tuple:
        inner = _noun(args[0], plural=True)
        what = f"of {inner}" if _is_variadic(tp) else f"of {len(args)} {inner}"
        return f"lists {what}" if plural else f"a list {what}"
    return " or ".join(_noun(a) for a in args)


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a mapping"
    if _is_list(value):
        return "a list"
    if _is_number(value):
        return "a number"
    return type(value).__name__


def _matches_kind(tp: Any, value: Any) -> bool:
    """Whether `value` has the shape of `tp` (used to pick the arm of a union)."""
    if tp is str or get_origin(tp) is Literal:
        return isinstance(value, str)
    if tp in (float, int):
        return _is_number(value)
    if tp is bool:
        return isinstance(value, bool)
    if is_dataclass(tp):
        return isinstance(value, Mapping)
    return _is_list(value)


def _parse(tp: Any, value: Any, default: Any, path: str, source: str) -> Any:
    """Convert plain data `value` at `path` to type `tp`.

    `default` fills the missing keys of a dataclass; for a list of
    dataclasses it is the item default.
    """
    if is_dataclass(tp):
        return _parse_dataclass(tp, value, default, path, source)
    origin, args = get_origin(tp), get_args(tp)
    if origin in (Union, UnionType):
        for arm in args:
            if _matches_kind(arm, value):
                if get_origin(arm) is Literal and value not in get_args(arm):
                    break  # a string that is none of the allowed words
                return _parse(arm, value, default, path, source)
        got = "" if isinstance(value, str) else f", got {_kind(value)}"
        _fail(source, path, value, f"expected {_noun(tp)}{got}")
    if origin is Literal:
        if isinstance(value, str) and value in args:
            return value
        _fail(source, path, value, f"expected {_noun(tp)}")
    if origin is tuple:
        if not _is_list(value):
            _fail(source, path, value, f"expected {_noun(tp)}, got {_kind(value)}")
        if _is_variadic(tp):
            arms = [args[0]] * len(value)
        elif len(value) != len(args):
            items = f"{len(value)} item" + ("" if len(value) == 1 else "s")
            _fail(source, path, value, f"expected {_noun(tp)}, got {items}")
        else:
            arms = list(args)
        return tuple(_parse(a, v, default, f"{path}[{i}]", source) for i, (a, v) in enumerate(zip(arms, value)))
    if tp not in (bool, str, int, float):
        raise TypeError(f"scenario field type {tp!r} has no parser")
    if not _matches_kind(tp, value):
        _fail(source, path, value, f"expected {_noun(tp)}, got {_kind(value)}")
    if tp in (bool, str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value) if tp is int else float(value)
    if not math.isfinite(value):
        _fail(source, path, value, "must be a finite number")
    if tp is float:
        return float(value)
    if not float(value).is_integer():
        _fail(source, path, value, "expected an integer, got a non-integral number")
    return int(value)


def _parse_dataclass(cls: type, data: Any, default: Any, path: str, source: str) -> Any:
    keys = [f for f in fields(cls) if f.metadata.get("yaml", True)]
    if not isinstance(data, Mapping):
        _fail(source, path, data, f"expected a mapping with keys {', '.join(f.name for f in keys)}; got {_kind(data)}")
    allowed = {f.name for f in keys}
    for key in data:
        if key not in allowed:
            _fail(source, _join(path, str(key)), data[key], f"unknown key; allowed keys: {', '.join(sorted(allowed))}")
    values = {}
    for f in keys:
        key_path = _join(path, f.name)
        current = getattr(default, f.name) if default is not None else f.default
        if f.name not in data:
            if current is dataclasses.MISSING:
                _fail(source, key_path, None, "missing required key")
            values[f.name] = current
            continue
        raw = data[f.name]
        inner_default = f.metadata.get("item_default") if _is_variadic(_hints(cls)[f.name]) else current
        if inner_default is dataclasses.MISSING:
            inner_default = None
        parsed = _parse(_hints(cls)[f.name], raw, inner_default, key_path, source)
        _check_bounds(f.metadata, parsed, raw, key_path, source)
        values[f.name] = parsed
    obj = cls(**values)
    for key, value, reason in _CROSS_CHECKS.get(cls, lambda _: ())(obj):
        _fail(source, _join(path, key), value, reason)
    return obj


def _check_bounds(checks: Mapping[str, Any], value: Any, raw: Any, path: str, source: str) -> None:
    if checks.get("nonempty") and len(value) == 0:
        _fail(source, path, raw, "must not be empty")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    bounds = (("ge", operator.ge, ">="), ("gt", operator.gt, ">"), ("le", operator.le, "<="), ("lt", operator.lt, "<"))
    for name, holds, sign in bounds:
        if name in checks and not holds(value, checks[name]):
            _fail(source, path, raw, f"must be {sign} {checks[name]}")


def _plain(value: Any) -> Any:
    if is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in fields(value) if f.metadata.get("yaml", True)}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


# --------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate plain data (a parsed YAML file) into a `Scenario`; missing keys take defaults."""
    scenario = _parse(Scenario, data, Scenario(), "", source)
    return dataclasses.replace(scenario, source=source)


def load_scenario_file(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate one YAML scenario file (an empty file is all defaults)."""
    source = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{source}: cannot read the file: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        data = YAML(typ="safe").load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        problem = exc.problem or exc.context or "syntax error"
        raise ScenarioError(f"{source}: {where}: not valid YAML: {problem}") from None
    except YAMLError as exc:
        raise ScenarioError(f"{source}: not valid YAML: {exc}") from None
    return scenario_from_dict({} if data is None else data, source)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package, sorted."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml"))


def load_scenario(spec: str | os.PathLike[str] | Scenario | Mapping[str, Any]) -> Scenario:
    """A `Scenario` from itself, a mapping, a YAML file path, or a shipped name (`approach`, `approach.yaml`)."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Mapping):
        return scenario_from_dict(spec)
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"load_scenario expects a name, path, mapping or Scenario, not {type(spec).__name__}")
    if Path(spec).exists():
        return load_scenario_file(spec)
    name = os.fspath(spec).removesuffix(".yaml")
    names = shipped_scenarios()
    if name in names:
        return load_scenario_file(SHIPPED_DIR / f"{name}.yaml")
    raise ScenarioError(
        f"{os.fspath(spec)}: no such file, and not a shipped scenario; shipped scenarios: {', '.join(names)}"
    )


# --------------------------------------------------------------------------
# Human summary (`marjam check FILE`)
# --------------------------------------------------------------------------


def _m(point: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in point) + ") m"


def _box(box: Box) -> str:
    return ", ".join(f"{axis} {lo:g}-{hi:g} m" for axis, lo, hi in zip("xyz", box.min, box.max))


def _start(start: str | tuple[float, ...]) -> str:
    return "random" if start == "random" else _m(start)


def budget_note(s: Scenario) -> str:
    """Whether the episode's power budget can bind, in words (`marjam check`, `marjam scenarios`)."""
    if s.budget_binds:
        return f"the budget binds: it runs out after {math.floor(s.full_power_slots):d} full-power slots"
    return "the budget cannot bind: full power in every slot stays within it"


def describe(s: Scenario) -> str:
    """A multi-line human summary of a scenario, every number with its unit."""
    t, c, r = s.time, s.constraints, s.reward
    lines = [
        f"scenario {s.name} (from {s.source})",
        f"  seed {s.seed}",
        f"  time: {t.slots} slots x {t.slot_s:g} s = {t.slots * t.slot_s:g} s",
        f"  agents: alice, J = {len(s.bobs)} jammer(s) (jamming {'on' if s.jamming else 'off'}), M = {s.n_eves} Eve(s)",
        f"  alice: box {_box(s.alice.box)}; start {_start(s.alice.start)}",
    ]
    lines += [f"  bob_{j}: box {_box(b.box)}; start {_start(b.start)}" for j, b in enumerate(s.bobs)]
    lines.append(
        f"  power per UAV: {c.p_min_mw:g}-{c.p_max_mw:g} mW per slot, budget {c.p_total_mw:g} mW per episode"
    )
    lines.append(f"  {budget_note(s)}")
    lines.append(
        f"  constraints: R_min {c.r_min:g} bit/s/Hz, interference at MU <= {c.interference_max_dbm:g} dBm, "
        f"Eve >= {c.eve_min_distance_to_alice_m:g} m from alice"
    )
    v = s.vessel
    lines.append(
        f"  vessel: start {_m(v.start)}, {len(v.route)} route waypoints, surge {v.surge_speed_mps:g} m/s"
    )
    for m, e in enumerate(s.eves):
        heading = "" if e.pattern != "random_walk" else (
            ", heading random" if e.heading_rad == "random" else f", heading {e.heading_rad:g} rad"
        )
        lines.append(
            f"  eve_{m}: {e.pattern} from {_m(e.start)} at {e.speed_mps:g} m/s{heading}, "
            f"altitude {e.altitude_m[0]:g}-{e.altitude_m[1]:g} m, "
            f"area x {e.area.min[0]:g}-{e.area.max[0]:g} m, y {e.area.min[1]:g}-{e.area.max[1]:g} m"
        )
    lines.append(
        f"  reward weights: w_secrecy {r.w_secrecy:g}, w_energy {r.w_energy:g} "
        f"(mu_secrecy {r.mu_secrecy:g} per bit/s/Hz, mu_energy {r.mu_energy:g} per J)"
    )
    return "\n".join(lines)
