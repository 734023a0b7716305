"""Names and bounds of every observation and state entry: the one place the layout is written down.

Observation of a UAV agent (float32, metres, seconds, radians):

==============================  =====================================================
entries                         meaning
==============================  =====================================================
``slot_frac``                   slot index n / N
``self.{x,y,z}_m``              the agent's own position
``self.budget_frac``            remaining power budget / P_total
``self.power_frac``             last slot's transmit power / P_max
``mu.{x,y,z}_m``                the MU's (vessel's) position, known exactly
``mu.{vx,vy,vz}_mps``           the MU's world-frame velocity
``<uav>.{x,y,z}_m``             every other UAV's position, in agent order
Alice: ``feedback.rate_mu``     last slot's MU rate (bit/s/Hz), fed back by the MU
jammer: ``feedback.interference_excess_db``   last slot's jammer power at the MU over I_0 (dB)
jammer: ``alice.power_frac``    Alice's last transmit power / P_max
``eve_m.hist[k].{x,y,z}_m, .mask``   Eve m's last Z observations, oldest first; zeros with mask 0 when unseen
==============================  =====================================================

The global state (for centralised critics): ``slot_frac``; the vessel's pose
``mu.{x,y,z}_m, mu.{roll,pitch,yaw}_rad`` and body velocities
``mu.{u,v,w}_mps, mu.{p,q,r}_rps``; per UAV ``<uav>.{x,y,z}_m``,
``<uav>.budget_frac``, ``<uav>.power_frac``; then every Eve's history as
in the observations.  `observation_layout`, `state_layout` and the bounds
below are what the environment's spaces are built from.  The offsets below
are where every block starts; `marjam.sim.kernel` writes the vectors from
them, and the layouts are built along them (each block checks its offset),
so names and entries cannot part (a test reads each name's value back).
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

WORLD_MARGIN_M = 100.0
# Bounds of the entries that are clipped, not bounded by the world box.
MAX_RATE_OBS = 64.0  # feedback.rate_mu, bit/s/Hz
INTERFERENCE_EXCESS_OBS_DB = 100.0  # feedback.interference_excess_db, +-
MAX_SPEED_OBS = 20.0  # the MU's velocities, m/s, +-
MAX_ANGULAR_RATE = MAX_SPEED_OBS  # body rates share the velocities' clip

# A UAV agent's observation: a fixed head, then blocks whose size depends on U.
OBS_SLOT_FRAC = 0
OBS_SELF_POSITION = 1  # x, y, z
OBS_SELF_BUDGET_FRAC = 4
OBS_SELF_POWER_FRAC = 5
OBS_MU_POSITION = 6  # x, y, z
OBS_MU_VELOCITY = 9  # vx, vy, vz
OBS_OTHER_UAVS = 12  # x, y, z of every other UAV, in agent order; then the feedback, then the Eves
EVE_HISTORY_ENTRY = 4  # x, y, z, mask of one past observation of one Eve
# The global state.
STATE_SLOT_FRAC = 0
STATE_MU_POSE = 1  # x, y, z, roll, pitch, yaw
STATE_MU_BODY_VELOCITY = 7  # u, v, w, p, q, r
STATE_UAVS = 13  # per UAV, in agent order: x, y, z, budget_frac, power_frac; then the Eves
STATE_PER_UAV = 5


@njit(cache=True)
def obs_feedback_offset(n_uavs):
    """Where an agent's feedback starts: Alice's ``feedback.rate_mu``; a jammer's
    ``feedback.interference_excess_db``, then ``alice.power_frac``."""
    return OBS_OTHER_UAVS + 3 * (n_uavs - 1)


@njit(cache=True)
def obs_eve_history_offset(n_uavs, alice):
    """Where an agent's Eve histories start: after Alice's one feedback entry or a jammer's two."""
    return obs_feedback_offset(n_uavs) + (1 if alice else 2)


@njit(cache=True)
def state_eve_history_offset(n_uavs):
    """Where the state's Eve histories start."""
    return STATE_UAVS + STATE_PER_UAV * n_uavs


def vector_sizes(n_uavs, n_eves, history):
    """(Alice's, a jammer's, the state's) vector lengths.  The kernel writes all UAVs'
    observations into one array [B, U, D_jammer]; Alice's is one entry shorter and leaves
    the last one 0."""
    eves = n_eves * history * EVE_HISTORY_ENTRY
    return (obs_eve_history_offset(n_uavs, True) + eves, obs_eve_history_offset(n_uavs, False) + eves,
            state_eve_history_offset(n_uavs) + eves)


def uav_names(scenario):
    """Controlled agents, in order: `alice`, then `bob_0` ... (none without jamming)."""
    return ["alice"] + [f"bob_{j}" for j in range(scenario.n_jammers)]


def eve_names(scenario):
    return [f"eve_{m}" for m in range(scenario.n_eves)]


def world_bounds(scenario):
    """A box holding every UAV box, Eve area and band, the vessel's route and the origin,
    widened by `WORLD_MARGIN_M`: the bounds of every position in observations."""
    points = [np.zeros(3), np.asarray(scenario.vessel.start, dtype=float)]
    for uav in [scenario.alice, *scenario.bobs]:
        points += [np.asarray(uav.box.min, dtype=float), np.asarray(uav.box.max, dtype=float)]
    for eve in scenario.eves:
        points += [np.array([*eve.area.min, eve.altitude_m[0]]), np.array([*eve.area.max, eve.altitude_m[1]])]
    points += [np.array([x, y, 0.0]) for x, y in scenario.vessel.route]
    stacked = np.stack(points)
    return stacked.min(axis=0) - WORLD_MARGIN_M, stacked.max(axis=0) + WORLD_MARGIN_M


@dataclass(frozen=True)
class Layout:
    """Entry names of a vector with their lower and upper bounds."""

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray

    def index(self, name):
        return self.names.index(name)

    def __len__(self):
        return len(self.names)


class _Builder:
    def __init__(self, world_low, world_high):
        self.world_low, self.world_high = world_low, world_high
        self.names, self.low, self.high = [], [], []

    def starts(self, offset):
        """Check that the next entry is the block that starts at `offset`."""
        assert len(self.names) == offset, (len(self.names), offset)

    def add(self, name, low, high):
        self.names.append(name)
        self.low.append(low)
        self.high.append(high)

    def position(self, prefix):
        for k, axis in enumerate("xyz"):
            self.add(f"{prefix}.{axis}_m", self.world_low[k], self.world_high[k])

    def eve_histories(self, scenario):
        for eve in eve_names(scenario):
            for k in range(scenario.observation.history):
                self.position(f"{eve}.hist[{k}]")
                self.add(f"{eve}.hist[{k}].mask", 0.0, 1.0)

    def build(self):
        return Layout(tuple(self.names), np.array(self.low, dtype=np.float32),
                      np.array(self.high, dtype=np.float32))


def observation_layout(scenario, agent):
    """Layout of `agent`'s observation."""
    agents = uav_names(scenario)
    if agent not in agents:
        raise KeyError(f"unknown agent {agent!r}; agents are {agents}")
    b = _Builder(*world_bounds(scenario))
    b.starts(OBS_SLOT_FRAC)
    b.add("slot_frac", 0.0, 1.0)
    b.starts(OBS_SELF_POSITION)
    b.position("self")
    b.starts(OBS_SELF_BUDGET_FRAC)
    b.add("self.budget_frac", 0.0, 1.0)
    b.starts(OBS_SELF_POWER_FRAC)
    b.add("self.power_frac", 0.0, 1.0)
    b.starts(OBS_MU_POSITION)
    b.position("mu")
    b.starts(OBS_MU_VELOCITY)
    for axis in "xyz":
        b.add(f"mu.v{axis}_mps", -MAX_SPEED_OBS, MAX_SPEED_OBS)
    b.starts(OBS_OTHER_UAVS)
    for other in agents:
        if other != agent:
            b.position(other)
    b.starts(obs_feedback_offset(len(agents)))
    if agent == "alice":
        b.add("feedback.rate_mu", 0.0, MAX_RATE_OBS)
    else:
        b.add("feedback.interference_excess_db", -INTERFERENCE_EXCESS_OBS_DB, INTERFERENCE_EXCESS_OBS_DB)
        b.add("alice.power_frac", 0.0, 1.0)
    b.starts(obs_eve_history_offset(len(agents), agent == "alice"))
    b.eve_histories(scenario)
    return b.build()


def state_layout(scenario):
    """Layout of the global state returned by `state()`."""
    b = _Builder(*world_bounds(scenario))
    b.starts(STATE_SLOT_FRAC)
    b.add("slot_frac", 0.0, 1.0)
    b.starts(STATE_MU_POSE)
    b.position("mu")
    for angle in ("roll", "pitch", "yaw"):
        b.add(f"mu.{angle}_rad", -np.pi, np.pi)
    b.starts(STATE_MU_BODY_VELOCITY)
    for axis in "uvw":
        b.add(f"mu.{axis}_mps", -MAX_SPEED_OBS, MAX_SPEED_OBS)
    for axis in "pqr":
        b.add(f"mu.{axis}_rps", -MAX_ANGULAR_RATE, MAX_ANGULAR_RATE)
    uavs = uav_names(scenario)
    for u, uav in enumerate(uavs):
        b.starts(STATE_UAVS + STATE_PER_UAV * u)
        b.position(uav)
        b.add(f"{uav}.budget_frac", 0.0, 1.0)
        b.add(f"{uav}.power_frac", 0.0, 1.0)
    b.starts(state_eve_history_offset(len(uavs)))
    b.eve_histories(scenario)
    return b.build()
