"""Scenario files: typed, frozen configuration and its loader (docs/MODEL.md, "Scenario files").

A scenario is a tree of frozen dataclasses whose defaults are the model's
values (docs/MODEL.md), so a YAML file need only say what differs. The loader is generic
(`marjam.validation`, which validates training, algorithm and experiment
configs too): it walks the dataclass fields and their type hints, fills
missing keys from the defaults, refuses unknown keys, wrong types, non-finite
numbers and values outside each field's bounds (declared next to the field),
then runs a short list of cross-field checks (boxes, starts, bands). Every refusal is a
`ScenarioError` of the form ``<file>: <key.path>: <value>: <reason>``.

This is the edge of the data flow: everything downstream trusts a `Scenario`.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import os
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError

from .errors import InvalidConfig
from .files import MAX_CONFIG_BYTES, read_text
from .physics.vessel import HULL, VESSEL_COLUMNS, _substeps, natural_periods_s
from .validation import CROSS_CHECKS, Problems, parse_config, plain, setting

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
"""Eve motion patterns (docs/MODEL.md, "Eves: motion, observation and prediction"): what the
Gauss-Markov heading mean points at."""

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

# Plausibility bounds (docs/MODEL.md, "Scenario files", has the table and the reasons).
MAX_COORDINATE_M = 100_000.0
"""Largest |coordinate| of any position, box, area, route point or waypoint, m (100 km)."""
MAX_ALTITUDE_M = 10_000.0
"""Highest UAV box corner or Eve altitude, m; the lowest is the sea surface, 0 m."""
MAX_VESSEL_START_Z_M = 2.0
"""Largest |z| of the vessel's start: it floats at the surface (farther, its heave integration diverges)."""
MAX_AGENTS = 64
"""Most jammers (`bobs`) and most Eves (`eves`) a scenario lists, each."""
MAX_EVE_HISTORY_ENTRIES = 4096
"""Most `observation.history` x number of Eves: each entry is 4 numbers of every observation."""
MAX_NAME_CHARS = 200
"""Longest scenario name."""
MIN_CARRIER_HZ = 1e8
"""Lowest carrier frequency (100 MHz): the free-space law at the 1 m distance floor needs the far field."""
VESSEL_MASS_RANGE_KG = (50.0, 1000.0)
"""Vessel masses the hull model (its constants are a 100 kg boat's) integrates stably."""
VESSEL_INERTIA_RATIO = 10.0
"""Most inertia_v_kgm2 / inertia_h_kgm2 and, twice that, inertia_h_kgm2 / inertia_v_kgm2."""
MIN_NATURAL_PERIOD_S = 0.5
"""Shortest heave, roll or pitch natural period: ten of the vessel integrator's 0.05 s sub-steps."""
MAX_WAVE_STEEPNESS = 1.0 / 7.0
"""Highest wave_height_m / wavelength (the breaking limit; wavelength g T^2 / (2 pi) in deep water)."""
MAX_VESSEL_BANK_BYTES = 1 << 30
"""Largest vessel bank, bank_size x (slots + 1) x 15 float64 (1 GiB)."""
MAX_VESSEL_SUBSTEPS = 1_000_000_000
"""Most RK4 sub-steps of the vessel bank (max(bank_size, 1) x slots x sub-steps per slot): ~20 minutes."""
_XY = {"ge": -MAX_COORDINATE_M, "le": MAX_COORDINATE_M}


class ScenarioError(InvalidConfig):
    """A scenario that cannot be loaded: ``<file>: <key.path>: <value>: <reason>``."""


# --------------------------------------------------------------------------
# The configuration tree
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the ENU world frame, metres (C1, C3)."""

    min: Vec3 = setting(dataclasses.MISSING, **_XY)
    """Lower corner `[x, y, z]`, m."""
    max: Vec3 = setting(dataclasses.MISSING, **_XY)
    """Upper corner `[x, y, z]`, m."""


@dataclass(frozen=True)
class Area:
    """A horizontal rectangle an Eve keeps to, metres."""

    min: Vec2 = setting((0.0, 0.0), **_XY)
    """Lower corner `[x, y]`, m."""
    max: Vec2 = setting((500.0, 600.0), **_XY)
    """Upper corner `[x, y]`, m."""


@dataclass(frozen=True)
class TimeConfig:
    """The episode clock (docs/MODEL.md, "World, time and agents")."""

    slots: int = setting(100, ge=1, le=10_000)
    """Number of slots `N`; an episode is truncated after slot `N`."""
    slot_s: float = setting(1.0, gt=0, le=60)
    """Slot length, s."""


@dataclass(frozen=True)
class U2VConfig:
    """UAV-to-vessel path loss and fading (III-C)."""

    ref_distance_m: float = setting(2600.0, ge=1, le=1e5)
    """Reference distance `d_r`, m."""
    exponent_index: float = setting(1.5, ge=0, le=10)
    """Path-loss index `I_r`."""
    offset_db: float = setting(116.7, ge=-100, le=300)
    """Path-loss offset `P_d`, dB."""
    shadowing_std_db: float = setting(2.0, ge=0, le=30)
    """Log-normal shadowing standard deviation, dB; 0 disables shadowing."""
    rician_k: float = setting(31.3, ge=0, le=1e6)
    """Rician factor `K` (linear)."""
    small_scale_fading: bool = True
    """Draw the Rician small-scale term; off gives `|C|^2 = beta` exactly."""


@dataclass(frozen=True)
class ChannelConfig:
    """Radio parameters (III-C, Table)."""

    carrier_hz: float = setting(2.4e9, ge=MIN_CARRIER_HZ, le=1e11)
    """Carrier frequency `f`, Hz (U2U free-space loss); below `MIN_CARRIER_HZ` the free-space gain at
    the 1 m distance floor exceeds 1 and, near 0 Hz, overflows."""
    noise_dbm: float = setting(-107.0, ge=-200, le=30)
    """Noise power `sigma^2`, dBm."""
    antenna_gain_dbi: float = setting(8.0, ge=-30, le=60)
    """Antenna gain `G_A = G_B`, dBi."""
    u2v: U2VConfig = U2VConfig()
    """UAV-to-vessel channel."""


@dataclass(frozen=True)
class ConstraintConfig:
    """Hard constraints C5-C8 and the Eve security distance (IV)."""

    p_min_mw: float = setting(0.0, ge=0, le=10_000)
    """Lowest transmit power an action maps to, mW."""
    p_max_mw: float = setting(4.0, ge=0, le=10_000)
    """Highest transmit power an action maps to, mW.  At the defaults N * P_max = P_total, so the
    per-slot range alone keeps the episode's budget (paper V-A); above that the budget binds."""
    p_total_mw: float = setting(400.0, ge=0, le=1e8)
    """Power budget per UAV over the episode (sum of slot powers), mW (C6, C7)."""
    r_min: float = setting(0.0014, ge=0, le=100)
    """Minimum MU rate `R_min`, bit/s/Hz (C5)."""
    interference_max_dbm: float = setting(-74.0, ge=-200, le=60)
    """Most jammer power allowed at the MU `I_0`, dBm (C8)."""
    eve_min_distance_to_alice_m: float = setting(30.0, ge=0, le=10_000)
    """No Eve comes closer than this to Alice, m."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights and scales (V-A): `r = w1 mu1 C_s - w2 mu2 E - mu3 W1 - mu4 W2`."""

    w_secrecy: float = setting(0.6, ge=0, le=100)
    """`w1`, weight of the secrecy rate."""
    w_energy: float = setting(0.4, ge=0, le=100)
    """`w2`, weight of the propulsion energy."""
    mu_secrecy: float = setting(1.0, ge=0, le=1e6)
    """`mu1`, scale of the secrecy rate, per bit/s/Hz."""
    mu_energy: float = setting(1.0e-3, ge=0, le=1e6)
    """`mu2`, scale of the energy, per J."""
    mu_rate_penalty: float = setting(10.0, ge=0, le=1e6)
    """`mu3`, scale of the MU-rate penalty `W1`."""
    mu_interference_penalty: float = setting(1.0, ge=0, le=1e6)
    """`mu4`, scale of the interference penalty `W2`, per dB."""


@dataclass(frozen=True)
class PropulsionConfig:
    """Rotary-wing propulsion power model (III-D; Zeng, Xu & Zhang 2019)."""

    blade_profile_w: float = setting(79.86, ge=0, le=10_000)
    """Blade profile power in hover `P0`, W."""
    induced_w: float = setting(88.63, ge=0, le=10_000)
    """Induced power in hover `Pi`, W."""
    tip_speed_mps: float = setting(120.0, ge=10, le=400)
    """Rotor blade tip speed `U_tip`, m/s."""
    induced_velocity_mps: float = setting(4.03, ge=0.5, le=50)
    """Mean rotor induced velocity in hover `v0`, m/s."""
    fuselage_drag_ratio: float = setting(0.6, ge=0, le=10)
    """Fuselage drag ratio `d0`."""
    air_density_kgpm3: float = setting(1.225, ge=0, le=2)
    """Air density `rho`, kg/m^3."""
    rotor_solidity: float = setting(0.05, ge=0, le=1)
    """Rotor solidity `s`."""
    rotor_area_m2: float = setting(0.503, ge=0, le=100)
    """Rotor disc area `A`, m^2."""


@dataclass(frozen=True)
class UAVConfig:
    """Airframe shared by Alice and the jammers (docs/MODEL.md, "Actions and hard constraints"
    and "UAV energy")."""

    mass_kg: float = setting(2.0, ge=0, le=500)
    """UAV mass `m`, kg."""
    max_speed_h_mps: float = setting(20.0, ge=0, le=100)
    """Horizontal speed limit `v_h_max`, m/s."""
    max_speed_v_mps: float = setting(5.0, ge=0, le=50)
    """Vertical speed limit `v_v_max`, m/s."""
    propulsion: PropulsionConfig = PropulsionConfig()
    """Propulsion power model."""


@dataclass(frozen=True)
class UAVAgentConfig:
    """Where one controlled UAV may fly and where it starts."""

    box: Box
    """Flight box (C1, C3)."""
    start: Literal["random"] | Vec3 = setting("random", **_XY)
    """`"random"` (uniform in the box, from the episode seed) or a point in the box, m."""


ALICE_BOX = Box(min=(100.0, 100.0, 50.0), max=(200.0, 200.0, 70.0))
"""The paper's Alice box, m."""
JAMMER_BOX = Box(min=(200.0, 400.0, 50.0), max=(300.0, 500.0, 70.0))
"""The paper's Bob (jammer) box, m: what a jammer listed without a box gets."""
_JAMMER = UAVAgentConfig(box=JAMMER_BOX)


@dataclass(frozen=True)
class SeaState:
    """Strength of the random wind, current and wave disturbances on the vessel (III-B)."""

    wind_speed_mps: float = setting(5.0, ge=0, le=40)
    """Mean wind speed, m/s."""
    current_speed_mps: float = setting(0.3, ge=0, le=5)
    """Sea current speed, m/s."""
    wave_height_m: float = setting(0.5, ge=0, le=15)
    """Significant wave height, m; at most `MAX_WAVE_STEEPNESS` of the wavelength."""
    wave_period_s: float = setting(6.0, ge=1, le=30)
    """Peak wave period, s."""


@dataclass(frozen=True)
class VesselConfig:
    """The marine user (MU): a 6-DOF vessel following a route (III-B)."""

    start: Vec3 = setting((150.0, 300.0, 0.0), **_XY)
    """Position at slot 0, m; z within `MAX_VESSEL_START_Z_M` of the surface."""
    route: tuple[Vec2, ...] = setting(((150.0, 300.0), (250.0, 300.0)), nonempty=True, **_XY)
    """Waypoints `[x, y]` the thrust controller follows, m."""
    surge_speed_mps: float = setting(1.0, ge=0, le=10)
    """Target surge speed, m/s."""
    max_yaw_rate_rps: float = setting(0.5, ge=0, le=2)
    """Yaw-rate limit, rad/s."""
    mass_kg: float = setting(100.0, ge=VESSEL_MASS_RANGE_KG[0], le=VESSEL_MASS_RANGE_KG[1])
    """Vessel mass, kg: the hull model's damping, stiffness and areas are a 100 kg boat's, and a much
    lighter or heavier one makes its integration diverge."""
    inertia_h_kgm2: float = setting(300.0, ge=20, le=10_000)
    """Horizontal (roll/pitch) moment of inertia, kg m^2."""
    inertia_v_kgm2: float = setting(150.0, ge=20, le=10_000)
    """Vertical (yaw) moment of inertia, kg m^2."""
    sea_state: SeaState = SeaState()
    """Disturbance strengths."""
    bank_size: int = setting(128, ge=0, le=4096)
    """Pre-integrated trajectories per scenario; 0 integrates a fresh one every episode."""


@dataclass(frozen=True)
class EveConfig:
    """One eavesdropping UAV moved by a Gauss-Markov random walk
    (docs/MODEL.md, "Eves: motion, observation and prediction")."""

    pattern: EvePattern = "approach"
    """What the heading mean points at: one of `EVE_PATTERNS`."""
    start: Vec3 = setting((240.0, 440.0, 60.0), **_XY)
    """Position at slot 0, m; inside `area` and the altitude band."""
    speed_mps: float = setting(1.5, ge=0, le=100)
    """Asymptotic mean speed `xi`, m/s."""
    speed_std_mps: float = setting(0.3, ge=0, le=50)
    """Speed noise `sigma_g`, m/s."""
    heading_std_rad: float = setting(0.3, ge=0, le=2 * math.pi)
    """Heading noise `sigma_g`, rad."""
    memory: float = setting(0.8, gt=0, lt=1)
    """Memory level `l_g` in (0, 1)."""
    heading_rad: Literal["random"] | float = setting("random", ge=-2 * math.pi, le=2 * math.pi)
    """Mean heading for `random_walk`, rad from +x counter-clockwise, or `"random"` (drawn per episode)."""
    altitude_m: Vec2 = setting((50.0, 70.0), ge=0, le=MAX_ALTITUDE_M)
    """Altitude band `[lo, hi]`, m."""
    altitude_std_m: float = setting(0.5, ge=0, le=1000)
    """Step of the bounded altitude random walk, m."""
    area: Area = Area()
    """Horizontal area the Eve keeps to."""
    waypoints: tuple[Vec2, ...] = setting((), **_XY)
    """Waypoints `[x, y]` for the `waypoints` pattern, m."""


@dataclass(frozen=True)
class ObservationConfig:
    """Partial observation of the Eves (docs/MODEL.md, "Eves: motion, observation and prediction")."""

    eve_detect_prob: float = setting(0.8, ge=0, le=1)
    """Probability that an Eve's position is observed in a slot."""
    eve_position_noise_m: float = setting(1.0, ge=0, le=1000)
    """Standard deviation of the observation noise, per axis, m."""
    history: int = setting(10, ge=1, le=1000)
    """Observations `Z` of each Eve kept in the raw observation."""


@dataclass(frozen=True)
class Scenario:
    """One validated scenario: what a YAML file describes (docs/MODEL.md, "Scenario files")."""

    name: str = setting("custom", nonempty=True)
    """Scenario name, reported in results."""
    seed: int = setting(0, ge=0, le=2**32 - 1)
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
    bobs: tuple[UAVAgentConfig, ...] = setting((_JAMMER,), nonempty=True, item_default=_JAMMER)
    """The jammers `bob_0 ... bob_{J-1}`; a listed jammer without a box gets `JAMMER_BOX`."""
    vessel: VesselConfig = VesselConfig()
    """The marine user."""
    eves: tuple[EveConfig, ...] = setting((EveConfig(),), nonempty=True, item_default=EveConfig())
    """The eavesdroppers `eve_0 ... eve_{M-1}`."""
    observation: ObservationConfig = ObservationConfig()
    """Partial observation of the Eves."""
    source: str = setting("<dict>", yaml=False)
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
        reward = parse_config(RewardConfig, given, "weights", default=self.reward, error=ScenarioError,
                              path="reward")
        return dataclasses.replace(self, reward=reward)

    def to_dict(self) -> dict[str, Any]:
        """Every file key as plain YAML-able data (tuples become lists; `source` is left out)."""
        return plain(self)

    def changed(self, weights: tuple[float, float] | None = None, jamming: bool | None = None) -> Scenario:
        """This scenario with the reward `weights` ``(w1, w2)`` (`with_weights`) unless None, and
        the jammers switched off when `jamming` is False (None or True keep the scenario's own):
        what the CLI's ``--weights`` / ``--no-jamming`` and an experiment's grid point ask."""
        scenario = self if weights is None else self.with_weights(*weights)
        return scenario if jamming is None or jamming else dataclasses.replace(scenario, jamming=False)


# --------------------------------------------------------------------------
# Cross-field checks: each yields (key relative to the object, value, reason)
# --------------------------------------------------------------------------


def _corner_problems(lo: tuple[float, ...], hi: tuple[float, ...]) -> Problems:
    for axis, (a, b) in enumerate(zip(lo, hi)):
        if a > b:
            yield "min", list(lo), f"min exceeds max {list(hi)} on axis {'xyz'[axis]}"
            return


def _box_problems(box: Box) -> Problems:
    yield from _corner_problems(box.min, box.max)
    for key, corner in (("min", box.min), ("max", box.max)):
        if not 0.0 <= corner[2] <= MAX_ALTITUDE_M:
            yield f"{key}[2]", corner[2], f"altitude must be within 0-{MAX_ALTITUDE_M:g} m (the sea surface to 10 km)"


def _sea_problems(sea: SeaState) -> Problems:

    wavelength = HULL.gravity_mps2 * sea.wave_period_s ** 2 / (2.0 * math.pi)  # deep water
    if sea.wave_height_m > MAX_WAVE_STEEPNESS * wavelength:
        yield "wave_height_m", sea.wave_height_m, (
            f"steeper than a wave can be: at most 1/7 of the {wavelength:.3g} m wavelength of a "
            f"{sea.wave_period_s:g} s wave, {MAX_WAVE_STEEPNESS * wavelength:.3g} m (or lengthen wave_period_s)")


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

    start = vessel.start[:2]
    if all(math.dist(start, point) < HULL.acceptance_radius_m for point in vessel.route):
        yield "route", [list(p) for p in vessel.route], (
            f"needs a waypoint at least {HULL.acceptance_radius_m} m from the start {list(start)} "
            "(to keep the vessel in place, set surge_speed_mps: 0)")
    yield from _hull_problems(vessel)


def _hull_problems(vessel: VesselConfig) -> Problems:
    """What keeps the vessel's integration stable: its hull constants (`marjam.physics.vessel.HULL`) are a
    100 kg boat's, integrated in sub-steps of at most 0.05 s."""

    if abs(vessel.start[2]) > MAX_VESSEL_START_Z_M:
        yield "start[2]", vessel.start[2], (
            f"the vessel floats: its start z must be within {MAX_VESSEL_START_Z_M:g} m of the surface (0 m)")
    ih, iv = vessel.inertia_h_kgm2, vessel.inertia_v_kgm2
    if iv > VESSEL_INERTIA_RATIO * ih or ih > 2 * VESSEL_INERTIA_RATIO * iv:
        yield "inertia_v_kgm2", iv, (
            f"inertia_v_kgm2 / inertia_h_kgm2 = {iv / ih:.3g} must be within 1/{2 * VESSEL_INERTIA_RATIO:g}-"
            f"{VESSEL_INERTIA_RATIO:g} (beyond, the gyroscopic coupling makes the integration diverge)")
        return
    periods = natural_periods_s(vessel.mass_kg, ih)
    mode, period = min(periods.items(), key=lambda item: item[1])
    if period < MIN_NATURAL_PERIOD_S:
        yield "inertia_h_kgm2", ih, (
            f"with mass_kg {vessel.mass_kg:g} the {mode} natural period is {period:.3g} s, shorter than "
            f"{MIN_NATURAL_PERIOD_S:g} s (ten of the integrator's sub-steps): raise inertia_h_kgm2 or lower mass_kg")


_CONTROL_CATEGORIES = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}
"""Unicode categories a scenario name may not hold: controls (escape, newline, tab), format
characters (bidirectional overrides), surrogates, private and unassigned code points, line and
paragraph separators."""


def _scenario_problems(s: Scenario) -> Problems:
    """Counts and products that would make a valid-looking scenario exhaust memory or time."""

    if len(s.name) > MAX_NAME_CHARS:
        yield "name", s.name, f"longer than {MAX_NAME_CHARS} characters ({len(s.name)})"
    control = next((c for c in s.name if unicodedata.category(c) in _CONTROL_CATEGORIES), None)
    if control is not None:
        # a name reaches the terminal, the report's Markdown and its CSV: an escape sequence, a
        # newline or a bidirectional override there would rewrite what they show
        yield "name", s.name, (f"holds the control character U+{ord(control):04X}: a name is printed, so it "
                               "may hold letters, digits, spaces and punctuation only")
    for key, items, what in (("bobs", s.bobs, "jammers"), ("eves", s.eves, "Eves")):
        if len(items) > MAX_AGENTS:
            yield key, len(items), f"lists more than {MAX_AGENTS} {what}"
    entries = s.observation.history * s.n_eves
    if entries > MAX_EVE_HISTORY_ENTRIES:
        yield "observation.history", s.observation.history, (
            f"x {s.n_eves} Eves = {entries} history entries, over {MAX_EVE_HISTORY_ENTRIES}: every observation "
            f"would hold {4 * entries} Eve numbers (lower history or the number of Eves)")
    bank, slots = s.vessel.bank_size, s.time.slots
    size = bank * (slots + 1) * len(VESSEL_COLUMNS) * 8
    if size > MAX_VESSEL_BANK_BYTES:
        yield "vessel.bank_size", bank, (
            f"a bank of {bank} trajectories x {slots + 1} rows x {len(VESSEL_COLUMNS)} float64 is "
            f"{size / 2**30:.3g} GiB, over {MAX_VESSEL_BANK_BYTES / 2**30:g} GiB: lower vessel.bank_size or "
            "time.slots (0 integrates one trajectory per episode instead)")
        return
    substeps = max(bank, 1) * slots * _substeps(s.time.slot_s, HULL)
    if substeps > MAX_VESSEL_SUBSTEPS:
        yield "vessel.bank_size", bank, (
            f"integrating {max(bank, 1)} vessel trajectories of {slots} slots x "
            f"{_substeps(s.time.slot_s, HULL)} sub-steps = {substeps:.3g} RK4 sub-steps, over "
            f"{MAX_VESSEL_SUBSTEPS:.0e} (about 20 minutes): lower vessel.bank_size, time.slots or time.slot_s")


CROSS_CHECKS.update({
    Box: _box_problems,
    SeaState: _sea_problems,
    Scenario: _scenario_problems,
    VesselConfig: _vessel_problems,
    Area: _area_problems,
    UAVAgentConfig: _agent_problems,
    ConstraintConfig: _constraint_problems,
    EveConfig: _eve_problems,
})


# --------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate plain data (a parsed YAML file) into a `Scenario`; missing keys take defaults."""
    scenario = parse_config(Scenario, data, source, default=Scenario(), error=ScenarioError)
    return dataclasses.replace(scenario, source=source)


def load_scenario_file(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate one YAML scenario file (an empty file is all defaults): a regular file of
    at most `marjam.files.MAX_CONFIG_BYTES` (a FIFO, a device or a folder is refused unopened)."""
    source = os.fspath(path)
    text = read_text(path, "scenario file", MAX_CONFIG_BYTES, error=ScenarioError)
    try:
        data = YAML(typ="safe").load(text)
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply to be read (lists or mappings inside one another "
                            "thousands of times): not a scenario file") from None
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        problem = exc.problem or exc.context or "syntax error"
        raise ScenarioError(f"{source}: {where}: not valid YAML: {problem}") from None
    except YAMLError as exc:
        raise ScenarioError(f"{source}: not valid YAML: {exc}") from None
    except ValueError as exc:  # Python's limit on an integer's digits, met while the YAML is read
        problem = ("an integer of more than 4,300 digits" if "digits" in str(exc) else
                   " ".join(str(exc).split())[:120])
        raise ScenarioError(f"{source}: not a scenario file marjam reads: {problem} (no key takes a number "
                            "that large)") from None
    return scenario_from_dict({} if data is None else data, source)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package, sorted."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml"))


def load_scenario(spec: str | os.PathLike[str] | Scenario | Mapping[str, Any]) -> Scenario:
    """A `Scenario` from itself, a mapping, a YAML file path, or a shipped name (`approach`, `approach.yaml`).

    A path that exists and is not a folder is read as the file (a FIFO or a device is refused);
    a folder is never a scenario file: one named like a shipped scenario (an ``approach/`` in the
    working directory) leaves the shipped scenario meant, any other is refused as a folder."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Mapping):
        return scenario_from_dict(spec)
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"load_scenario expects a name, path, mapping or Scenario, not {type(spec).__name__}")
    name = os.fspath(spec).removesuffix(".yaml")
    names = shipped_scenarios()
    folder = Path(spec).is_dir()
    if Path(spec).exists() and not folder:
        return load_scenario_file(spec)
    if name in names:
        return load_scenario_file(SHIPPED_DIR / f"{name}.yaml")
    if folder:
        raise ScenarioError(f"{os.fspath(spec)}: a folder, not a scenario file (a YAML file, or the name of a "
                            f"shipped scenario: {', '.join(names)})")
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
    changed = overrides(s)
    lines.append("  other settings off their defaults (each key's suffix is its unit): "
                 + (", ".join(f"{key} {_plain_value(value)} (default {_plain_value(was)})"
                              for key, value, was in changed) if changed else "none"))
    return "\n".join(lines)


_SUMMARISED = ("name", "alice", "bobs", "eves")
"""The top-level keys `describe` shows in full, whatever their values."""


def overrides(s: Scenario) -> list[tuple[str, Any, Any]]:
    """[(dotted key, the scenario's value, the default)] of every setting outside `_SUMMARISED`
    that differs from a default scenario's: what a file changes beyond the summary's lines."""
    def walk(ours, default, path):
        if isinstance(ours, dict) and isinstance(default, dict):
            for key, value in ours.items():
                yield from walk(value, default.get(key), f"{path}.{key}" if path else key)
        elif ours != default:
            yield path, ours, default

    default = Scenario().to_dict()
    return [row for key, value in s.to_dict().items() if key not in _SUMMARISED
            for row in walk(value, default.get(key), key)]


def _plain_value(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
