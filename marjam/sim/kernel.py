"""The compiled slot step of docs/MODEL.md, "One step, in order", over a batch of independent
episodes.

`step_batch` advances every episode of a batch by one slot in one call, in
that section's order, one helper per step: `_move_uavs` (3), `_move_eves` (4),
`_map_powers` (5), `_link_gains` and the physics' `slot_outcome` (6, 7),
`_observe_eves` and `_write_vectors` (8).  It reads each episode's random
draws from the buffers that `draw_episodes` fills at reset; `reset_batch`
places the episodes whose mask is set at their starts.  All are compiled
with numba: the per-slot work of one episode is ~150 scalar operations,
which numpy's per-call overhead would dominate.  The physics they call are
the elementwise functions of `marjam.physics`.

What the kernels read and write travels in named tuples, each spelled once
here: `Params` (the scenario's numbers, `pack_parameters`), `State` (each
copy's episode in progress and its last slot's metrics), `Vectors` (the
observations and the state, `marjam.sim.layout`'s order), `Draws` (each
episode's random numbers) and `Links` (the slot's link gains, scratch).
`allocate` gives every per-copy array its shape and type.  Their fields are
scalars and arrays only: numba's threaded loop takes a tuple's fields as its
arguments, and a tuple inside a tuple is not one it can take.
"""

import hashlib
import os
import types
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from .. import physics
from ..physics.channels import (
    dbm_to_w,
    free_space_gain,
    loss_db_to_gain,
    rician_power_gain,
    u2v_path_loss_db,
)
from ..physics.energy import propulsion_power_w, slot_energy_j

# numba's OpenMP layer (its first choice where TBB is absent) sets the OpenMP thread count of the
# thread that launches it, which is torch's too (MKL runs on the same runtime): after one threaded
# step, such as the predictor's window collection, a trainer asked for one torch thread ran its
# updates on two, many times slower beside another busy process (benchmarks/README.md,
# "Environment throughput"). numba's own work queue leaves OpenMP alone; a user's
# NUMBA_THREADING_LAYER still wins.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"
from ..physics.eves import (
    PATTERN_CODES,
    STATIC,
    WAYPOINTS,
    gauss_markov,
    mean_heading_rad,
    next_heading_rad,
    push_out_horizontally,
    wrap_angle_rad,
)
from ..physics.slot import slot_outcome
from ..physics.uav import (
    clip_to_box,
    horizontal_displacement_m,
    transmit_power_w,
    vertical_displacement_m,
)
from ..physics.vessel import (
    ROW_ATTITUDE,
    ROW_BODY_VELOCITY,
    ROW_POSITION,
    ROW_WORLD_VELOCITY,
)
from . import layout
from .layout import (
    EVE_HISTORY_ENTRY,
    INTERFERENCE_EXCESS_OBS_DB,
    MAX_RATE_OBS,
    MAX_SPEED_OBS,
    OBS_MU_POSITION,
    OBS_MU_VELOCITY,
    OBS_OTHER_UAVS,
    OBS_SELF_BUDGET_FRAC,
    OBS_SELF_POSITION,
    OBS_SELF_POWER_FRAC,
    OBS_SLOT_FRAC,
    STATE_MU_BODY_VELOCITY,
    STATE_MU_POSE,
    STATE_PER_UAV,
    STATE_SLOT_FRAC,
    STATE_UAVS,
    obs_eve_history_offset,
    obs_feedback_offset,
    state_eve_history_offset,
    vector_sizes,
)

WAYPOINT_REACHED_M = 2.0
CALLS_PER_BATCH = 64
"""A batch's copies are stepped (and reset) in at most this many calls, each of a run of copies: a
call hands over every named tuple's fields, which one copy's step is too short to pay for."""

# Numba freezes the globals a kernel reads into its machine code (the vessel row's `ROW_*`, the
# layout's offsets, the physics' codes), links the compiled functions it calls into it, and caches
# the result on disk checked against this file's timestamp and size only: changed in their own
# modules, they would leave the cached kernels stale.  So the kernels that read them are cached under
# names that carry a digest of those modules' sources (`_named_for_cache`): a change there, a fresh
# compile.  The modules are every one the kernels import from, and theirs in turn (slot: channels,
# reward); a new import belongs here too.
_COMPILED_IN = (physics.channels, physics.energy, physics.eves, physics.reward, physics.slot, physics.uav,
                physics.vessel, layout)
_COMPILED_IN_DIGEST = hashlib.blake2b(b"".join(Path(m.__file__).read_bytes() for m in _COMPILED_IN),
                                      digest_size=6).hexdigest()


def _named_for_cache(fn):
    """`fn`, its qualified name (which names its file in numba's cache) followed by `_COMPILED_IN_DIGEST`."""
    fn.__qualname__ = f"{fn.__qualname__}_{_COMPILED_IN_DIGEST}"
    return fn


class NormalOffsets(NamedTuple):
    """Layout of one slot's row of an episode's standard normals (`normal_offsets`)."""

    motion: int  # Eve motion: speed, heading, altitude per Eve
    shadow: int  # U2V shadowing, per UAV
    fading: int  # U2V fading, re and im per UAV
    observation: int  # Eve observation noise, x, y, z per Eve
    per_slot: int  # the row's length


@njit(cache=True)
def normal_offsets(n_uavs, n_eves):
    """Layout of one episode's standard normals: ``[N + 1, per_slot]``, slot by slot, each
    slot's row holding, in order, Eve motion (speed, heading, altitude per Eve), U2V
    shadowing (per UAV), U2V fading (re, im per UAV) and Eve observation noise
    (x, y, z per Eve).  Slot 0 (the reset) uses only the observation noise."""
    motion = 0
    shadow = motion + 3 * n_eves
    fading = shadow + n_uavs
    observation = fading + 2 * n_uavs
    return NormalOffsets(motion, shadow, fading, observation, observation + 3 * n_eves)


class Params(NamedTuple):
    """A scenario's numbers as the kernels read them (`pack_parameters` builds one).  It holds
    every field of `marjam.physics.slot.SlotConstants`, so it is what the kernel hands
    `slot_outcome`."""

    # sizes and switches
    slots: int  # N
    history: int  # Z, observations kept per Eve
    n_uavs: int  # U: Alice, then the jammers that take part
    n_eves: int  # M
    vessel_bank_size: int  # 0: every copy integrates its own trajectory at reset
    small_scale_fading: bool
    # UAV flight and energy (docs/MODEL.md, "Actions and hard constraints" and "UAV energy"); the
    # rotor's constants are `propulsion_power_w`'s
    slot_s: float
    max_speed_h_mps: float
    max_speed_v_mps: float
    uav_mass_kg: float
    blade_profile_w: float  # P0
    induced_w: float  # Pi
    tip_speed_mps: float  # U_tip
    induced_velocity_mps: float  # v0
    fuselage_drag_ratio: float  # d0
    air_density_kgpm3: float  # rho
    rotor_solidity: float  # s
    rotor_area_m2: float  # A
    # powers and constraints (C5-C8, the security distance)
    p_min_w: float
    p_max_w: float
    p_total_w: float
    r_min_bps_hz: float
    interference_max_w: float  # I_0
    eve_min_distance_m: float  # from Alice
    # channels (docs/MODEL.md, "Channels and rates")
    carrier_hz: float
    noise_w: float
    antenna_gain: float  # G_A = G_B, linear
    ref_distance_m: float  # U2V d_r
    exponent_index: float  # U2V I_r
    offset_db: float  # U2V P_d
    shadowing_std_db: float
    rician_k: float
    # reward (docs/MODEL.md, "Reward and penalties")
    w_secrecy: float
    w_energy: float
    mu_secrecy: float
    mu_energy: float
    mu_rate_penalty: float
    mu_interference_penalty: float
    # Eve observations (docs/MODEL.md, "Eves: motion, observation and prediction") and the layout
    # of each slot's normals (`normal_offsets`)
    eve_detect_prob: float
    eve_position_noise_m: float
    motion_offset: int
    shadow_offset: int
    fading_offset: int
    observation_offset: int
    normals_per_slot: int
    # boxes and starts
    world_box_m: np.ndarray  # [2, 3] min, max: positions in the vectors are clipped to it
    uav_box_m: np.ndarray  # [U, 2, 3] min, max
    uav_start_m: np.ndarray  # [U, 3], unless uav_start_random
    uav_start_random: np.ndarray  # [U] bool: a uniform start in the box
    # every Eve's motion (docs/MODEL.md, "Eves: motion, observation and prediction"), one row per Eve
    eve_pattern: np.ndarray  # [M] int64, `marjam.physics.eves.PATTERN_CODES`
    eve_speed_mps: np.ndarray  # [M] the speed's mean
    eve_speed_std_mps: np.ndarray  # [M]
    eve_heading_std_rad: np.ndarray  # [M]
    eve_memory: np.ndarray  # [M] l_g
    eve_heading_rad: np.ndarray  # [M] the fixed mean heading, unless eve_heading_is_random
    eve_heading_is_random: np.ndarray  # [M] bool: the mean heading is drawn per episode
    eve_altitude_m: np.ndarray  # [M, 2] the band: low, high
    eve_altitude_std_m: np.ndarray  # [M] the altitude's random-walk step
    eve_area_m: np.ndarray  # [M, 2, 2] the area: (min, max) x (x, y)
    eve_start_m: np.ndarray  # [M, 3]
    eve_waypoints_m: np.ndarray  # [M, W, 2] (x, y), the `waypoints` pattern's route
    eve_n_waypoints: np.ndarray  # [M] int64, how many of the W are the Eve's


class State(NamedTuple):
    """Each copy's episode in progress and its last slot's metrics (leading axis B).  A
    checkpoint keeps these, `Vectors` and `Draws`; `allocate` gives the shapes."""

    slot: np.ndarray  # [B] int64, n
    vessel_index: np.ndarray  # [B] int64, the copy's trajectory in the vessel bank
    uav_pos: np.ndarray  # [B, U, 3] m
    uav_flight_speed: np.ndarray  # [B, U] v_f of the last slot, m/s
    uav_budget: np.ndarray  # [B, U] W left
    uav_power: np.ndarray  # [B, U] W transmitted in the last slot
    eve_pos: np.ndarray  # [B, M, 3] m
    eve_speed: np.ndarray  # [B, M] m/s
    eve_heading: np.ndarray  # [B, M] rad
    eve_fixed_heading: np.ndarray  # [B, M] the mean heading of `random_walk` and `static`, rad
    eve_waypoint: np.ndarray  # [B, M] int64, the waypoint an Eve heads for
    eve_hist: np.ndarray  # [B, M, Z, 4] the last Z observations, oldest first: x, y, z, mask
    eve_estimate: np.ndarray  # [B, M, 3] the last observed position
    eve_estimate_valid: np.ndarray  # [B, M] bool: an Eve was seen this episode
    last_rate_mu: np.ndarray  # [B] R_M fed back to Alice (0 after a reset)
    last_interference_w: np.ndarray  # [B] jammer power at the MU fed back to the jammers
    # the last slot's metrics (docs/MODEL.md, "What every step reports")
    rate_mu: np.ndarray  # [B] bit/s/Hz
    rate_eve: np.ndarray  # [B, M]
    secrecy_eve: np.ndarray  # [B, M] R_M - R_Em
    secrecy: np.ndarray  # [B] C_s
    secrecy_unclipped: np.ndarray  # [B]
    energy_j: np.ndarray  # [B, U]
    interference_w: np.ndarray  # [B]
    violations: np.ndarray  # [B, 2] bool: rate (C5), interference (C8)
    reward_terms: np.ndarray  # [B, 4] secrecy, energy, rate penalty, interference penalty
    reward: np.ndarray  # [B]


class Vectors(NamedTuple):
    """What the agents and critics see (`marjam.sim.layout` names every entry)."""

    obs: np.ndarray  # [B, U, D_jammer] float32, every UAV's observation, Alice first
    state: np.ndarray  # [B, D_state] float32
    final_obs: np.ndarray  # [B, U, D_jammer] the last slot's obs of an episode that just ended
    final_state: np.ndarray  # [B, D_state]


class Draws(NamedTuple):
    """Every random number of each copy's episode, drawn at its reset (`draw_episodes`)."""

    start_uniforms: np.ndarray  # [B, 3 U + M + 1]
    uniforms: np.ndarray  # [B, (N + 1) M] float32, Eve detections
    normals: np.ndarray  # [B, (N + 1) per_slot] float32, laid out by `normal_offsets`


class Links(NamedTuple):
    """The slot's link gains (scratch, written and read within a step)."""

    u2v_gain: np.ndarray  # [B, U] |C|^2 from each UAV to the MU
    u2u_gain: np.ndarray  # [B, U, M] beta from each UAV to each Eve


def allocate(num_envs, params):
    """Zeroed (State, Vectors, Draws, Links) for `num_envs` copies of a scenario's `params`."""
    B, U, M, Z, N = num_envs, params.n_uavs, params.n_eves, params.history, params.slots
    _, d_obs, d_state = vector_sizes(U, M, Z)
    f64, f32, i64 = np.float64, np.float32, np.int64

    def zeros(*shape, dtype=f64):
        return np.zeros(shape, dtype=dtype)

    state = State(
        slot=zeros(B, dtype=i64), vessel_index=zeros(B, dtype=i64), uav_pos=zeros(B, U, 3),
        uav_flight_speed=zeros(B, U), uav_budget=zeros(B, U), uav_power=zeros(B, U), eve_pos=zeros(B, M, 3),
        eve_speed=zeros(B, M), eve_heading=zeros(B, M), eve_fixed_heading=zeros(B, M),
        eve_waypoint=zeros(B, M, dtype=i64), eve_hist=zeros(B, M, Z, EVE_HISTORY_ENTRY),
        eve_estimate=zeros(B, M, 3), eve_estimate_valid=zeros(B, M, dtype=np.bool_), last_rate_mu=zeros(B),
        last_interference_w=zeros(B), rate_mu=zeros(B), rate_eve=zeros(B, M), secrecy_eve=zeros(B, M),
        secrecy=zeros(B), secrecy_unclipped=zeros(B), energy_j=zeros(B, U), interference_w=zeros(B),
        violations=zeros(B, 2, dtype=np.bool_), reward_terms=zeros(B, 4), reward=zeros(B))
    vectors = Vectors(obs=zeros(B, U, d_obs, dtype=f32), state=zeros(B, d_state, dtype=f32),
                      final_obs=zeros(B, U, d_obs, dtype=f32), final_state=zeros(B, d_state, dtype=f32))
    draws = Draws(start_uniforms=zeros(B, 3 * U + M + 1), uniforms=zeros(B, (N + 1) * M, dtype=f32),
                  normals=zeros(B, (N + 1) * params.normals_per_slot, dtype=f32))
    return state, vectors, draws, allocate_links(num_envs, params)


def allocate_links(num_envs, params):
    """The `Links` scratch of `num_envs` copies."""
    return Links(u2v_gain=np.zeros((num_envs, params.n_uavs)),
                 u2u_gain=np.zeros((num_envs, params.n_uavs, params.n_eves)))


# --- small helpers ------------------------------------------------------------
# The per-copy functions below index arrays with full indices rather than taking
# views (`x[b]`): a view costs an atomic reference count, which threads contend for.

@njit(cache=True, inline="always")
def _world_clip(value, params, axis):
    return min(max(value, params.world_box_m[0, axis]), params.world_box_m[1, axis])


@njit(cache=True, inline="always")
def _fraction(part, whole):
    """part / whole in [0, 1]; 0 when whole is 0 (a UAV with no budget at all)."""
    return min(part / whole, 1.0) if whole > 0.0 else 0.0


@njit(cache=True, inline="always")
def _distance_m(ax, ay, az, bx, by, bz):
    return np.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)


@njit(cache=True, inline="always")
def _eve_target(b, m, params, state, mu_x, mu_y):
    """Where Eve m heads: its current waypoint (`waypoints`), else the MU."""
    if params.eve_pattern[m] == WAYPOINTS:
        w = state.eve_waypoint[b, m]
        return params.eve_waypoints_m[m, w, 0], params.eve_waypoints_m[m, w, 1]
    return mu_x, mu_y


_EXPONENT_BITS = np.uint64(0x7FF0_0000_0000_0000)


@njit(cache=True)
def _all_finite(actions):
    """Whether every action entry is finite (its exponent bits not all set): one branch-free
    pass, measured faster than the search below, which only a bad batch needs
    (benchmarks/README.md, "Profile at B = 8192")."""
    bits = actions.reshape(-1).view(np.uint64)
    bad = False
    for i in range(bits.shape[0]):
        bad |= (bits[i] & _EXPONENT_BITS) == _EXPONENT_BITS
    return not bad


@njit(cache=True)
def _first_invalid_action(actions):
    """Index (b * U + u) of the first UAV with a NaN or infinite action entry, or -1."""
    n_batch, n_uavs = actions.shape[0], actions.shape[1]
    for b in range(n_batch):
        for u in range(n_uavs):
            for k in range(4):
                if not np.isfinite(actions[b, u, k]):
                    return b * n_uavs + u
    return -1


# --- the steps of docs/MODEL.md, "One step, in order", one copy b at a time ---------------
# Every step's helper is inlined (numba's IR inliner) into the loops of `_step_copies` and
# `_reset_copies`, which the batch functions call once per run of copies: a call boundary per
# helper, its named tuples handed over field by field, measured slower (benchmarks/README.md,
# "Design choices, measured").  Inlined into the `prange` loop itself, numba 0.68's threaded build
# lost the writes through the tuples.

@njit(cache=True, inline="always")
def _move_uavs(b, actions, params, state):
    """Step 3: every UAV flies its clipped action inside its box.  Writes each UAV's slot
    energy (of the displacement actually flown: docs/MODEL.md, "UAV energy") and returns their sum, J."""
    slot_s = params.slot_s
    total_energy = 0.0
    for u in range(params.n_uavs):
        ax = min(max(actions[b, u, 0], -1.0), 1.0)
        ay = min(max(actions[b, u, 1], -1.0), 1.0)
        az = min(max(actions[b, u, 2], -1.0), 1.0)
        hx, hy = horizontal_displacement_m(ax, ay, params.max_speed_h_mps, slot_s)
        vz = vertical_displacement_m(az, params.max_speed_v_mps, slot_s)
        old_x, old_y, old_z = state.uav_pos[b, u, 0], state.uav_pos[b, u, 1], state.uav_pos[b, u, 2]
        new_x = clip_to_box(old_x + hx, params.uav_box_m[u, 0, 0], params.uav_box_m[u, 1, 0])
        new_y = clip_to_box(old_y + hy, params.uav_box_m[u, 0, 1], params.uav_box_m[u, 1, 1])
        new_z = clip_to_box(old_z + vz, params.uav_box_m[u, 0, 2], params.uav_box_m[u, 1, 2])
        v_h = np.sqrt((new_x - old_x) ** 2 + (new_y - old_y) ** 2) / slot_s
        v_v = abs(new_z - old_z) / slot_s
        v_f = np.sqrt(v_h * v_h + v_v * v_v)
        p_fly = propulsion_power_w(v_h, params.blade_profile_w, params.induced_w, params.tip_speed_mps,
                                   params.induced_velocity_mps, params.fuselage_drag_ratio, params.air_density_kgpm3,
                                   params.rotor_solidity, params.rotor_area_m2)
        state.energy_j[b, u] = slot_energy_j(p_fly, slot_s, params.uav_mass_kg, v_f, state.uav_flight_speed[b, u],
                                             new_z - old_z)
        total_energy += state.energy_j[b, u]
        state.uav_flight_speed[b, u] = v_f
        state.uav_pos[b, u, 0], state.uav_pos[b, u, 1], state.uav_pos[b, u, 2] = new_x, new_y, new_z
    return total_energy


@njit(cache=True, inline="always")
def _move_eves(b, n, params, draws, state, mu_x, mu_y):
    """Step 4: Gauss-Markov speed and heading towards the pattern's mean (the MU at slot n,
    or a waypoint), then the altitude band, the distance to Alice and the area."""
    slot_s = params.slot_s
    for m in range(params.n_eves):
        pattern = params.eve_pattern[m]
        x, y, z = state.eve_pos[b, m, 0], state.eve_pos[b, m, 1], state.eve_pos[b, m, 2]
        if pattern != STATIC:
            noise = n * params.normals_per_slot + params.motion_offset + 3 * m
            if pattern == WAYPOINTS:
                w = state.eve_waypoint[b, m]
                reach = max(WAYPOINT_REACHED_M, state.eve_speed[b, m] * slot_s)
                if np.hypot(params.eve_waypoints_m[m, w, 0] - x, params.eve_waypoints_m[m, w, 1] - y) <= reach:
                    state.eve_waypoint[b, m] = (w + 1) % params.eve_n_waypoints[m]
            tx, ty = _eve_target(b, m, params, state, mu_x, mu_y)
            mean = mean_heading_rad(pattern, x, y, tx, ty, state.eve_fixed_heading[b, m])
            memory = params.eve_memory[m]
            speed = max(0.0, gauss_markov(state.eve_speed[b, m], params.eve_speed_mps[m], memory,
                                          params.eve_speed_std_mps[m], draws.normals[b, noise]))
            heading = next_heading_rad(state.eve_heading[b, m], mean, memory, params.eve_heading_std_rad[m],
                                       draws.normals[b, noise + 1])
            state.eve_speed[b, m], state.eve_heading[b, m] = speed, heading
            x += speed * slot_s * np.cos(heading)
            y += speed * slot_s * np.sin(heading)
            z = min(max(z + params.eve_altitude_std_m[m] * draws.normals[b, noise + 2], params.eve_altitude_m[m, 0]),
                    params.eve_altitude_m[m, 1])
        x, y = push_out_horizontally(x, y, z, state.uav_pos[b, 0, 0], state.uav_pos[b, 0, 1], state.uav_pos[b, 0, 2],
                                     params.eve_min_distance_m)
        state.eve_pos[b, m, 0] = min(max(x, params.eve_area_m[m, 0, 0]), params.eve_area_m[m, 1, 0])
        state.eve_pos[b, m, 1] = min(max(y, params.eve_area_m[m, 0, 1]), params.eve_area_m[m, 1, 1])
        state.eve_pos[b, m, 2] = z


@njit(cache=True, inline="always")
def _map_powers(b, actions, params, state):
    """Step 5: each UAV's clipped power action mapped onto [P_min, P_max], capped by its
    remaining budget, and debited."""
    for u in range(params.n_uavs):
        p = min(max(actions[b, u, 3], -1.0), 1.0)
        power = transmit_power_w(p, params.p_min_w, params.p_max_w, state.uav_budget[b, u])
        state.uav_power[b, u] = power
        state.uav_budget[b, u] = max(state.uav_budget[b, u] - power, 0.0)


@njit(cache=True, inline="always")
def _link_gains(b, n, params, draws, state, links, mu_x, mu_y, mu_z):
    """Step 6's channels at slot-n positions: shadowing and fading read, |C|^2 from every UAV
    to the MU (U2V) and beta from every UAV to every Eve (U2U, no fading)."""
    row = n * params.normals_per_slot
    for u in range(params.n_uavs):
        d = _distance_m(state.uav_pos[b, u, 0], state.uav_pos[b, u, 1], state.uav_pos[b, u, 2], mu_x, mu_y, mu_z)
        shadow = params.shadowing_std_db * draws.normals[b, row + params.shadow_offset + u]
        beta = loss_db_to_gain(u2v_path_loss_db(d, params.ref_distance_m, params.exponent_index, params.offset_db,
                                                shadow))
        if params.small_scale_fading:
            f = row + params.fading_offset + 2 * u
            beta *= rician_power_gain(params.rician_k, draws.normals[b, f], draws.normals[b, f + 1])
        links.u2v_gain[b, u] = beta
    for m in range(params.n_eves):
        for u in range(params.n_uavs):
            d = _distance_m(state.uav_pos[b, u, 0], state.uav_pos[b, u, 1], state.uav_pos[b, u, 2],
                            state.eve_pos[b, m, 0], state.eve_pos[b, m, 1], state.eve_pos[b, m, 2])
            links.u2u_gain[b, u, m] = free_space_gain(d, params.carrier_hz)


@njit(cache=True, inline="always")
def _record_outcome(b, outcome, state):
    """Steps 6 and 7's results: the slot's rates, secrecy, penalties and reward, and the
    feedback the next observations carry."""
    state.rate_mu[b] = outcome.rate_mu
    state.secrecy_unclipped[b] = outcome.secrecy_unclipped
    state.secrecy[b] = outcome.secrecy
    state.interference_w[b] = outcome.interference_w
    state.violations[b, 0] = outcome.rate_violated
    state.violations[b, 1] = outcome.interference_violated
    state.reward_terms[b, 0] = outcome.secrecy_term
    state.reward_terms[b, 1] = outcome.energy_term
    state.reward_terms[b, 2] = outcome.rate_term
    state.reward_terms[b, 3] = outcome.interference_term
    state.reward[b] = outcome.reward
    state.last_rate_mu[b] = outcome.rate_mu
    state.last_interference_w[b] = outcome.interference_w


@njit(cache=True, inline="always")
def _observe_eves(b, n, params, draws, state):
    """Step 8 (and the reset): draw slot n's Eve observations (detection, then noise) and
    append them to the histories."""
    n_eves, history = params.n_eves, params.history
    for m in range(n_eves):
        for k in range(history - 1):
            for c in range(EVE_HISTORY_ENTRY):
                state.eve_hist[b, m, k, c] = state.eve_hist[b, m, k + 1, c]
        last = history - 1
        if draws.uniforms[b, n * n_eves + m] < params.eve_detect_prob:
            base = n * params.normals_per_slot + params.observation_offset + 3 * m
            for k in range(3):
                seen = _world_clip(state.eve_pos[b, m, k] + params.eve_position_noise_m * draws.normals[b, base + k],
                                   params, k)
                state.eve_hist[b, m, last, k] = seen
                state.eve_estimate[b, m, k] = seen
            state.eve_hist[b, m, last, 3] = 1.0
            state.eve_estimate_valid[b, m] = True
        else:
            for c in range(EVE_HISTORY_ENTRY):
                state.eve_hist[b, m, last, c] = 0.0


@njit(cache=True, inline="always")
def _write_vectors(b, params, vessel_bank, state, vectors):
    """Step 8 (and the reset): copy b's observations (obs[b, u], Alice first) and state, at
    `marjam.sim.layout`'s offsets."""
    n_uavs, n_eves, history = params.n_uavs, params.n_eves, params.history
    obs, vec = vectors.obs, vectors.state
    v, n = state.vessel_index[b], state.slot[b]
    slot_frac = n / params.slots
    feedback = obs_feedback_offset(n_uavs)
    for u in range(n_uavs):
        obs[b, u, OBS_SLOT_FRAC] = slot_frac
        for k in range(3):
            obs[b, u, OBS_SELF_POSITION + k] = state.uav_pos[b, u, k]
        obs[b, u, OBS_SELF_BUDGET_FRAC] = _fraction(state.uav_budget[b, u], params.p_total_w)
        obs[b, u, OBS_SELF_POWER_FRAC] = _fraction(state.uav_power[b, u], params.p_max_w)
        for k in range(3):
            obs[b, u, OBS_MU_POSITION + k] = _world_clip(vessel_bank[v, n, ROW_POSITION + k], params, k)
            obs[b, u, OBS_MU_VELOCITY + k] = min(max(vessel_bank[v, n, ROW_WORLD_VELOCITY + k], -MAX_SPEED_OBS),
                                                 MAX_SPEED_OBS)
        i = OBS_OTHER_UAVS
        for other in range(n_uavs):
            if other != u:
                for k in range(3):
                    obs[b, u, i + k] = state.uav_pos[b, other, k]
                i += 3
        if u == 0:
            obs[b, u, feedback] = min(state.last_rate_mu[b], MAX_RATE_OBS)
        else:
            excess = 10.0 * np.log10(max(state.last_interference_w[b], 1e-300) / params.interference_max_w)
            obs[b, u, feedback] = min(max(excess, -INTERFERENCE_EXCESS_OBS_DB), INTERFERENCE_EXCESS_OBS_DB)
            obs[b, u, feedback + 1] = _fraction(state.uav_power[b, 0], params.p_max_w)
        # each Eve's last Z observations, oldest first, as (x, y, z, mask)
        i = obs_eve_history_offset(n_uavs, u == 0)
        for m in range(n_eves):
            for k in range(history):
                for c in range(EVE_HISTORY_ENTRY):
                    obs[b, u, i] = state.eve_hist[b, m, k, c]
                    i += 1
    vec[b, STATE_SLOT_FRAC] = slot_frac
    # the pose (x, y, z clipped to the world box, then roll, pitch, yaw) and the body velocities (u ... r) in one
    # loop: a loop per block measured ~2 % slower at B = 1024
    for k in range(6):
        vec[b, STATE_MU_POSE + k] = (_world_clip(vessel_bank[v, n, ROW_POSITION + k], params, k) if k < 3
                                     else vessel_bank[v, n, ROW_ATTITUDE + k - 3])
        vec[b, STATE_MU_BODY_VELOCITY + k] = min(max(vessel_bank[v, n, ROW_BODY_VELOCITY + k], -MAX_SPEED_OBS),
                                                 MAX_SPEED_OBS)
    for u in range(n_uavs):
        i = STATE_UAVS + STATE_PER_UAV * u
        for k in range(3):
            vec[b, i + k] = state.uav_pos[b, u, k]
        vec[b, i + 3] = _fraction(state.uav_budget[b, u], params.p_total_w)
        vec[b, i + 4] = _fraction(state.uav_power[b, u], params.p_max_w)
    i = state_eve_history_offset(n_uavs)
    for m in range(n_eves):
        for k in range(history):
            for c in range(EVE_HISTORY_ENTRY):
                vec[b, i] = state.eve_hist[b, m, k, c]
                i += 1


@njit(cache=True, inline="always")
def _step_one(b, actions, params, vessel_bank, draws, state, vectors, links):
    """Steps 2-8 of docs/MODEL.md, "One step, in order", for copy b (step 1, validation, is the batch's)."""
    n = state.slot[b] + 1
    # 1. actions clipped to [-1, 1] where they are read (validated before any copy is touched)
    # 2. the vessel advances to slot n (pre-integrated trajectory)
    v = state.vessel_index[b]
    mu_x, mu_y, mu_z = (vessel_bank[v, n, ROW_POSITION], vessel_bank[v, n, ROW_POSITION + 1],
                        vessel_bank[v, n, ROW_POSITION + 2])
    # 3. UAVs move inside their boxes; energy of the displacement actually flown
    total_energy = _move_uavs(b, actions, params, state)
    # 4. Eves move (their rule reads the MU and Alice at slot n)
    _move_eves(b, n, params, draws, state, mu_x, mu_y)
    # 5. powers mapped and budgets debited
    _map_powers(b, actions, params, state)
    # 6. shadowing and fading read; rates, secrecy and interference at slot-n positions
    _link_gains(b, n, params, draws, state, links, mu_x, mu_y, mu_z)
    # 7. penalties and reward
    outcome = slot_outcome(b, state.uav_power, links.u2v_gain, links.u2u_gain, total_energy, params,
                           state.rate_eve, state.secrecy_eve)
    _record_outcome(b, outcome, state)
    # 8. slot n's Eve observations, then everyone's observations
    state.slot[b] = n
    _observe_eves(b, n, params, draws, state)
    _write_vectors(b, params, vessel_bank, state, vectors)


# `_nrt=False`: numba's runtime off (no allocation possible in these loops: a compile error, not a
# leak).  With it on, every read of an array out of a named tuple costs an atomic increment and
# decrement of its reference count, measured several times slower (benchmarks/README.md,
# "Design choices, measured").
@njit(cache=True, _nrt=False)
@_named_for_cache
def _step_copies(first, last, actions, params, vessel_bank, draws, state, vectors, links):
    """Steps 2-8 for copies first ... last - 1."""
    for b in range(first, last):
        _step_one(b, actions, params, vessel_bank, draws, state, vectors, links)


@_named_for_cache
def _step_batch(actions, params, vessel_bank, draws, state, vectors, links):
    """Advance every episode by one slot (docs/MODEL.md, "One step, in order", steps 1-8).

    Returns -1, or the flat index b * U + u of the first UAV whose action holds a
    NaN or infinity; in that case nothing has been changed.
    """
    if not _all_finite(actions):
        return _first_invalid_action(actions)
    n_batch = actions.shape[0]
    per_call = (n_batch + CALLS_PER_BATCH - 1) // CALLS_PER_BATCH
    for call in prange((n_batch + per_call - 1) // per_call):
        first = call * per_call
        _step_copies(first, min(first + per_call, n_batch), actions, params, vessel_bank, draws, state, vectors,
                     links)
    return -1


@njit(cache=True, inline="always")
def _reset_one(b, params, vessel_bank, draws, state, vectors):
    """The reset of docs/MODEL.md, "One step, in order", for copy b: every UAV, Eve and the vessel
    at its start (slot 0)."""
    n_uavs, n_eves = params.n_uavs, params.n_eves
    start = draws.start_uniforms
    state.slot[b] = 0
    # Start uniforms, in order: 3 per UAV, 1 per Eve (random_walk mean heading), 1 vessel bank index.
    for u in range(n_uavs):
        for k in range(3):
            lo, hi = params.uav_box_m[u, 0, k], params.uav_box_m[u, 1, k]
            state.uav_pos[b, u, k] = (lo + start[b, 3 * u + k] * (hi - lo)) if params.uav_start_random[u] \
                else params.uav_start_m[u, k]
        state.uav_flight_speed[b, u] = 0.0
        state.uav_budget[b, u] = params.p_total_w
        state.uav_power[b, u] = 0.0
    bank_size = params.vessel_bank_size
    if bank_size > 0:
        state.vessel_index[b] = min(int(start[b, 3 * n_uavs + n_eves] * bank_size), bank_size - 1)
    else:
        state.vessel_index[b] = b  # this episode's own trajectory, integrated at reset
    v = state.vessel_index[b]
    for m in range(n_eves):
        for k in range(3):
            state.eve_pos[b, m, k] = params.eve_start_m[m, k]
        state.eve_waypoint[b, m] = 0
        if params.eve_heading_is_random[m]:
            state.eve_fixed_heading[b, m] = wrap_angle_rad(np.pi * (2.0 * start[b, 3 * n_uavs + m] - 1.0))
        else:
            state.eve_fixed_heading[b, m] = params.eve_heading_rad[m]
        pattern = params.eve_pattern[m]
        tx, ty = _eve_target(b, m, params, state, vessel_bank[v, 0, ROW_POSITION],
                             vessel_bank[v, 0, ROW_POSITION + 1])
        state.eve_heading[b, m] = mean_heading_rad(pattern, state.eve_pos[b, m, 0], state.eve_pos[b, m, 1], tx, ty,
                                                   state.eve_fixed_heading[b, m])
        state.eve_speed[b, m] = 0.0 if pattern == STATIC else params.eve_speed_mps[m]
        for k in range(params.history):
            for c in range(EVE_HISTORY_ENTRY):
                state.eve_hist[b, m, k, c] = 0.0
        for k in range(3):
            state.eve_estimate[b, m, k] = 0.0
        state.eve_estimate_valid[b, m] = False
    state.last_rate_mu[b] = 0.0
    state.last_interference_w[b] = 0.0
    _observe_eves(b, 0, params, draws, state)
    _write_vectors(b, params, vessel_bank, state, vectors)


@njit(cache=True, _nrt=False)
@_named_for_cache
def _reset_copies(first, last, mask, params, vessel_bank, draws, state, vectors):
    """The reset of every copy b in first ... last - 1 with mask[b]."""
    for b in range(first, last):
        if mask[b]:
            _reset_one(b, params, vessel_bank, draws, state, vectors)


@_named_for_cache
def _reset_batch(mask, params, vessel_bank, draws, state, vectors):
    """Place every episode b with mask[b] at its start (slot 0: the reset of docs/MODEL.md,
    "One step, in order")."""
    n_batch = mask.shape[0]
    per_call = (n_batch + CALLS_PER_BATCH - 1) // CALLS_PER_BATCH
    for call in prange((n_batch + per_call - 1) // per_call):
        first = call * per_call
        _reset_copies(first, min(first + per_call, n_batch), mask, params, vessel_bank, draws, state, vectors)


def _draw_episodes(mask, generators, draws):
    """Every random draw of the episodes about to start in the copies with mask[b], each from
    its copy's own `numpy.random.Generator` (numba runs NumPy's own algorithms on its
    state, so the streams are NumPy's): the start uniforms, the standard normals, then
    the detection uniforms (the order `marjam.sim.simulator` documents)."""
    start_uniforms, normals, uniforms = draws.start_uniforms, draws.normals, draws.uniforms
    for i in prange(mask.shape[0]):
        b = np.intp(i)
        if mask[b]:
            rng = generators[b]
            for k in range(start_uniforms.shape[1]):
                start_uniforms[b, k] = rng.random()
            for k in range(normals.shape[1]):
                normals[b, k] = rng.standard_normal()
            for k in range(uniforms.shape[1]):
                uniforms[b, k] = rng.random()


def _parallel_build(fn):
    """`fn` compiled with threads over its `prange` loop.  Numba's on-disk cache keys a
    function by its qualified name, not by its flags, so the threaded build gets a name
    of its own."""
    twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + "_parallel", fn.__defaults__)
    twin.__qualname__ = fn.__qualname__ + "_parallel"
    return njit(cache=True, parallel=True)(twin)


# One source, two builds: threads pay off only for large batches.
step_batch = njit(cache=True)(_step_batch)
step_batch_parallel = _parallel_build(_step_batch)
reset_batch = njit(cache=True)(_reset_batch)
reset_batch_parallel = _parallel_build(_reset_batch)
draw_episodes = njit(cache=True)(_draw_episodes)
draw_episodes_parallel = _parallel_build(_draw_episodes)


def pack_parameters(scenario, world_low_m, world_high_m, vessel_bank_size):
    """The scenario's numbers as the kernels' `Params` (every scalar a Python float, int or
    bool, so that every scenario compiles to the same kernel types)."""
    s = scenario
    uavs = [s.alice] + (list(s.bobs) if s.jamming else [])
    prop, c, u2v, r = s.uav.propulsion, s.constraints, s.channel.u2v, s.reward
    eves = s.eves
    waypoints = np.zeros((len(eves), max([len(e.waypoints) for e in eves] + [1]), 2))
    for m, e in enumerate(eves):
        if e.waypoints:
            waypoints[m, :len(e.waypoints)] = e.waypoints

    def per_eve(values, dtype=np.float64):
        return np.array(values, dtype=dtype).reshape(len(eves), *np.shape(values)[1:])

    offsets = normal_offsets(len(uavs), len(eves))
    return Params(
        slots=int(s.time.slots), history=int(s.observation.history), n_uavs=len(uavs), n_eves=len(eves),
        vessel_bank_size=int(vessel_bank_size), small_scale_fading=bool(u2v.small_scale_fading),
        slot_s=float(s.time.slot_s), max_speed_h_mps=float(s.uav.max_speed_h_mps),
        max_speed_v_mps=float(s.uav.max_speed_v_mps), uav_mass_kg=float(s.uav.mass_kg),
        blade_profile_w=float(prop.blade_profile_w), induced_w=float(prop.induced_w),
        tip_speed_mps=float(prop.tip_speed_mps), induced_velocity_mps=float(prop.induced_velocity_mps),
        fuselage_drag_ratio=float(prop.fuselage_drag_ratio), air_density_kgpm3=float(prop.air_density_kgpm3),
        rotor_solidity=float(prop.rotor_solidity), rotor_area_m2=float(prop.rotor_area_m2),
        p_min_w=float(c.p_min_mw * 1e-3), p_max_w=float(c.p_max_mw * 1e-3), p_total_w=float(c.p_total_mw * 1e-3),
        r_min_bps_hz=float(c.r_min), interference_max_w=float(dbm_to_w(c.interference_max_dbm)),
        eve_min_distance_m=float(c.eve_min_distance_to_alice_m),
        carrier_hz=float(s.channel.carrier_hz), noise_w=float(dbm_to_w(s.channel.noise_dbm)),
        antenna_gain=float(10.0 ** (s.channel.antenna_gain_dbi / 10.0)),
        ref_distance_m=float(u2v.ref_distance_m), exponent_index=float(u2v.exponent_index),
        offset_db=float(u2v.offset_db), shadowing_std_db=float(u2v.shadowing_std_db), rician_k=float(u2v.rician_k),
        w_secrecy=float(r.w_secrecy), w_energy=float(r.w_energy), mu_secrecy=float(r.mu_secrecy),
        mu_energy=float(r.mu_energy), mu_rate_penalty=float(r.mu_rate_penalty),
        mu_interference_penalty=float(r.mu_interference_penalty),
        eve_detect_prob=float(s.observation.eve_detect_prob),
        eve_position_noise_m=float(s.observation.eve_position_noise_m),
        motion_offset=offsets.motion, shadow_offset=offsets.shadow, fading_offset=offsets.fading,
        observation_offset=offsets.observation, normals_per_slot=offsets.per_slot,
        world_box_m=np.array([world_low_m, world_high_m], dtype=np.float64),
        uav_box_m=np.array([[a.box.min, a.box.max] for a in uavs], dtype=np.float64),
        uav_start_m=np.array([(0.0, 0.0, 0.0) if isinstance(a.start, str) else a.start for a in uavs],
                             dtype=np.float64),
        uav_start_random=np.array([isinstance(a.start, str) for a in uavs]),
        eve_pattern=per_eve([PATTERN_CODES[e.pattern] for e in eves], np.int64),
        eve_speed_mps=per_eve([e.speed_mps for e in eves]),
        eve_speed_std_mps=per_eve([e.speed_std_mps for e in eves]),
        eve_heading_std_rad=per_eve([e.heading_std_rad for e in eves]),
        eve_memory=per_eve([e.memory for e in eves]),
        eve_heading_rad=per_eve([0.0 if isinstance(e.heading_rad, str) else e.heading_rad for e in eves]),
        eve_heading_is_random=per_eve([isinstance(e.heading_rad, str) for e in eves], np.bool_),
        eve_altitude_m=per_eve([e.altitude_m for e in eves]),
        eve_altitude_std_m=per_eve([e.altitude_std_m for e in eves]),
        eve_area_m=per_eve([[e.area.min, e.area.max] for e in eves]),
        eve_start_m=per_eve([e.start for e in eves]),
        eve_waypoints_m=waypoints,
        eve_n_waypoints=per_eve([len(e.waypoints) for e in eves], np.int64),
    )
