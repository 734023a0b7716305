"""The compiled slot step of SPEC 8, over a batch of independent episodes.

`step_batch` advances every episode of a batch by one slot in one call, in
the order of SPEC 8, reading each episode's random draws from the buffers
that `marjam.sim.simulator` fills at reset; `reset_batch` places the episodes
whose mask is set at their starts.  Both are compiled with numba: the
per-slot work of one episode is ~150 scalar operations, which numpy's
per-call overhead would dominate.  The physics they call are the
elementwise functions of `channels`, `energy`, `uav`, `eves` and `reward`.

Scalar parameters travel in one float64 vector whose entries are named by
the constants below (`pack_parameters` builds it from a scenario).
"""

import types

import numpy as np
from numba import njit, prange

from ..physics.channels import (
    dbm_to_w,
    free_space_gain,
    loss_db_to_gain,
    rate_bps_hz,
    rician_power_gain,
    u2v_path_loss_db,
)
from ..physics.energy import propulsion_power_w, slot_energy_j
from ..physics.eves import (
    STATIC,
    WAYPOINTS,
    gauss_markov,
    mean_heading_rad,
    next_heading_rad,
    push_out_horizontally,
    wrap_angle_rad,
)
from ..physics.reward import interference_penalty_db, rate_penalty
from ..physics.uav import (
    clip_to_box,
    horizontal_displacement_m,
    transmit_power_w,
    vertical_displacement_m,
)

# --- float parameters -------------------------------------------------------
SLOT_S, MAX_SPEED_H, MAX_SPEED_V, UAV_MASS = 0, 1, 2, 3
BLADE_W, INDUCED_W, TIP_SPEED, INDUCED_V, DRAG_RATIO, AIR_DENSITY, SOLIDITY, ROTOR_AREA = range(4, 12)
P_MIN_W, P_MAX_W, P_TOTAL_W, R_MIN, INTERFERENCE_MAX_W, EVE_MIN_DISTANCE = range(12, 18)
CARRIER_HZ, NOISE_W, ANTENNA_GAIN, REF_DISTANCE, EXPONENT_INDEX, OFFSET_DB, SHADOW_STD, RICIAN_K = range(18, 26)
W_SECRECY, W_ENERGY, MU_SECRECY, MU_ENERGY, MU_RATE, MU_INTERFERENCE = range(26, 32)
DETECT_PROB, EVE_NOISE_M = 32, 33
WORLD_LOW, WORLD_HIGH = 34, 37  # three entries each: x, y, z
N_FLOAT_PARAMS = 40
# --- integer parameters -----------------------------------------------------
SLOTS, HISTORY, N_UAVS, N_EVES, FADING, VESSEL_BANK_SIZE = range(6)
N_INT_PARAMS = 6
# --- per-Eve parameters (rows of `eve_params`) ------------------------------
E_SPEED, E_SPEED_STD, E_HEADING_STD, E_MEMORY, E_ALT_LOW, E_ALT_HIGH, E_ALT_STD = range(7)
E_AREA_X0, E_AREA_Y0, E_AREA_X1, E_AREA_Y1, E_START_X, E_START_Y, E_START_Z = range(7, 14)
E_HEADING_FIXED, E_HEADING_IS_RANDOM, E_PATTERN, E_N_WAYPOINTS = range(14, 18)
N_EVE_PARAMS = 18

# Feedback bounds in observations.
MAX_RATE_OBS = 64.0
INTERFERENCE_EXCESS_OBS_DB = 100.0
MAX_SPEED_OBS = 20.0
WAYPOINT_REACHED_M = 2.0


@njit(cache=True)
def normal_offsets(n_uavs, n_eves):
    """Layout of one episode's standard normals: ``[N + 1, per_slot]``, slot by slot, each
    slot's row holding, in order, Eve motion (speed, heading, altitude per Eve), U2V
    shadowing (per UAV), U2V fading (re, im per UAV) and Eve observation noise
    (x, y, z per Eve).  Slot 0 (the reset) uses only the observation noise.
    Returns (motion, shadow, fading, observation, per_slot) offsets within a row."""
    motion = 0
    shadow = motion + 3 * n_eves
    fading = shadow + n_uavs
    detect = fading + 2 * n_uavs
    return motion, shadow, fading, detect, detect + 3 * n_eves


def observation_sizes(n_uavs, n_eves, history):
    """(Alice's, a jammer's, the state's) vector lengths; `marjam.sim.layout` names the entries.
    The kernels write all UAVs' observations into one array [B, U, D_jammer]; Alice's
    is one entry shorter and leaves the last one 0."""
    eve = n_eves * history * 4
    common = 1 + 5 + 6 + 3 * (n_uavs - 1)
    return common + 1 + eve, common + 2 + eve, 1 + 12 + 5 * n_uavs + eve


@njit(cache=True, inline="always")
def _world_clip(value, fp, axis):
    return min(max(value, fp[WORLD_LOW + axis]), fp[WORLD_HIGH + axis])


@njit(cache=True, inline="always")
def _fraction(part, whole):
    """part / whole in [0, 1]; 0 when whole is 0 (a UAV with no budget at all)."""
    return min(part / whole, 1.0) if whole > 0.0 else 0.0


# The per-copy functions below index arrays with full indices rather than taking
# views (`x[b]`): a view costs an atomic reference count, which threads contend for.

@njit(cache=True)
def _write_observations(b, fp, ip, vessel_bank, vessel_index, slot, uav_pos, uav_budget, uav_power,
                        eve_hist, last_rate_mu, last_interference_w, obs, state):
    """Write copy b's observations (obs[b, u], Alice first) and state, in `marjam.sim.layout`'s order."""
    n_uavs, n_eves, history = ip[N_UAVS], ip[N_EVES], ip[HISTORY]
    v, n = vessel_index[b], slot[b]
    slot_frac = n / ip[SLOTS]
    for u in range(n_uavs):
        obs[b, u, 0] = slot_frac
        for k in range(3):
            obs[b, u, 1 + k] = uav_pos[b, u, k]
        obs[b, u, 4] = _fraction(uav_budget[b, u], fp[P_TOTAL_W])
        obs[b, u, 5] = _fraction(uav_power[b, u], fp[P_MAX_W])
        for k in range(3):
            obs[b, u, 6 + k] = _world_clip(vessel_bank[v, n, k], fp, k)
            obs[b, u, 9 + k] = min(max(vessel_bank[v, n, 12 + k], -MAX_SPEED_OBS), MAX_SPEED_OBS)
        i = 12
        for other in range(n_uavs):
            if other != u:
                for k in range(3):
                    obs[b, u, i + k] = uav_pos[b, other, k]
                i += 3
        if u == 0:
            obs[b, u, i] = min(last_rate_mu[b], MAX_RATE_OBS)
            i += 1
        else:
            excess = 10.0 * np.log10(max(last_interference_w[b], 1e-300) / fp[INTERFERENCE_MAX_W])
            obs[b, u, i] = min(max(excess, -INTERFERENCE_EXCESS_OBS_DB), INTERFERENCE_EXCESS_OBS_DB)
            obs[b, u, i + 1] = _fraction(uav_power[b, 0], fp[P_MAX_W])
            i += 2
        # each Eve's last Z observations, oldest first, as (x, y, z, mask)
        for m in range(n_eves):
            for k in range(history):
                for c in range(4):
                    obs[b, u, i] = eve_hist[b, m, k, c]
                    i += 1
    state[b, 0] = slot_frac
    for k in range(6):
        state[b, 1 + k] = _world_clip(vessel_bank[v, n, k], fp, k) if k < 3 else vessel_bank[v, n, k]
        state[b, 7 + k] = min(max(vessel_bank[v, n, 6 + k], -MAX_SPEED_OBS), MAX_SPEED_OBS)
    i = 13
    for u in range(n_uavs):
        for k in range(3):
            state[b, i + k] = uav_pos[b, u, k]
        state[b, i + 3] = _fraction(uav_budget[b, u], fp[P_TOTAL_W])
        state[b, i + 4] = _fraction(uav_power[b, u], fp[P_MAX_W])
        i += 5
    for m in range(n_eves):
        for k in range(history):
            for c in range(4):
                state[b, i] = eve_hist[b, m, k, c]
                i += 1


@njit(cache=True)
def _observe_eves(b, n, fp, ip, uniforms, normals, detect_offset, per_slot, eve_pos, eve_hist, eve_estimate,
                  eve_estimate_valid):
    """Draw slot n's Eve observations (detection, then noise) and append them to the histories."""
    n_eves, history = ip[N_EVES], ip[HISTORY]
    for m in range(n_eves):
        for k in range(history - 1):
            for c in range(4):
                eve_hist[b, m, k, c] = eve_hist[b, m, k + 1, c]
        last = history - 1
        if uniforms[b, n * n_eves + m] < fp[DETECT_PROB]:
            base = n * per_slot + detect_offset + 3 * m
            for k in range(3):
                seen = _world_clip(eve_pos[b, m, k] + fp[EVE_NOISE_M] * normals[b, base + k], fp, k)
                eve_hist[b, m, last, k] = seen
                eve_estimate[b, m, k] = seen
            eve_hist[b, m, last, 3] = 1.0
            eve_estimate_valid[b, m] = True
        else:
            for c in range(4):
                eve_hist[b, m, last, c] = 0.0


@njit(cache=True, inline="always")
def _eve_target(b, m, eve_params, eve_waypoints, eve_waypoint, vessel_bank, v, n):
    """Where Eve m heads: its current waypoint (`waypoints`), else the MU at slot n."""
    if int(eve_params[m, E_PATTERN]) == WAYPOINTS:
        w = eve_waypoint[b, m]
        return eve_waypoints[m, w, 0], eve_waypoints[m, w, 1]
    return vessel_bank[v, n, 0], vessel_bank[v, n, 1]


@njit(cache=True)
def _reset_one(b, fp, ip, uav_box, uav_start, uav_start_random, eve_params, eve_waypoints, vessel_bank,
               start_uniforms, uniforms, normals, detect_offset, per_slot, slot, vessel_index, uav_pos,
               uav_flight_speed, uav_budget, uav_power, eve_pos, eve_speed, eve_heading, eve_fixed_heading, eve_waypoint,
               eve_hist, eve_estimate, eve_estimate_valid, last_rate_mu, last_interference_w, obs, state):
    n_uavs, n_eves = ip[N_UAVS], ip[N_EVES]
    slot[b] = 0
    # Start uniforms, in order: 3 per UAV, 1 per Eve (random_walk mean heading), 1 vessel bank index.
    for u in range(n_uavs):
        for k in range(3):
            lo, hi = uav_box[u, 0, k], uav_box[u, 1, k]
            uav_pos[b, u, k] = (lo + start_uniforms[b, 3 * u + k] * (hi - lo)) if uav_start_random[u] \
                else uav_start[u, k]
        uav_flight_speed[b, u] = 0.0
        uav_budget[b, u] = fp[P_TOTAL_W]
        uav_power[b, u] = 0.0
    bank_size = ip[VESSEL_BANK_SIZE]
    if bank_size > 0:
        vessel_index[b] = min(int(start_uniforms[b, 3 * n_uavs + n_eves] * bank_size), bank_size - 1)
    else:
        vessel_index[b] = b  # this episode's own trajectory, integrated at reset
    v = vessel_index[b]
    for m in range(n_eves):
        for k in range(3):
            eve_pos[b, m, k] = eve_params[m, E_START_X + k]
        eve_waypoint[b, m] = 0
        if eve_params[m, E_HEADING_IS_RANDOM] > 0.0:
            eve_fixed_heading[b, m] = wrap_angle_rad(np.pi * (2.0 * start_uniforms[b, 3 * n_uavs + m] - 1.0))
        else:
            eve_fixed_heading[b, m] = eve_params[m, E_HEADING_FIXED]
        pattern = int(eve_params[m, E_PATTERN])
        tx, ty = _eve_target(b, m, eve_params, eve_waypoints, eve_waypoint, vessel_bank, v, 0)
        eve_heading[b, m] = mean_heading_rad(pattern, eve_pos[b, m, 0], eve_pos[b, m, 1], tx, ty,
                                             eve_fixed_heading[b, m])
        eve_speed[b, m] = 0.0 if pattern == STATIC else eve_params[m, E_SPEED]
        for k in range(eve_hist.shape[2]):
            for c in range(4):
                eve_hist[b, m, k, c] = 0.0
        for k in range(3):
            eve_estimate[b, m, k] = 0.0
        eve_estimate_valid[b, m] = False
    last_rate_mu[b] = 0.0
    last_interference_w[b] = 0.0
    _observe_eves(b, 0, fp, ip, uniforms, normals, detect_offset, per_slot, eve_pos, eve_hist, eve_estimate,
                  eve_estimate_valid)
    _write_observations(b, fp, ip, vessel_bank, vessel_index, slot, uav_pos, uav_budget, uav_power,
                        eve_hist, last_rate_mu, last_interference_w, obs, state)


def _reset_batch(mask, fp, ip, uav_box, uav_start, uav_start_random, eve_params, eve_waypoints, vessel_bank,
                 start_uniforms, uniforms, normals, slot, vessel_index, uav_pos, uav_flight_speed, uav_budget,
                 uav_power, eve_pos, eve_speed, eve_heading, eve_fixed_heading, eve_waypoint, eve_hist,
                 eve_estimate, eve_estimate_valid, last_rate_mu, last_interference_w, obs, state):
    """Place every episode b with mask[b] at its start (slot 0, SPEC 8's reset)."""
    _, _, _, detect_offset, per_slot = normal_offsets(ip[N_UAVS], ip[N_EVES])
    for b in prange(mask.shape[0]):
        if mask[b]:
            _reset_one(b, fp, ip, uav_box, uav_start, uav_start_random, eve_params, eve_waypoints, vessel_bank,
                       start_uniforms, uniforms, normals, detect_offset, per_slot, slot, vessel_index, uav_pos,
                       uav_flight_speed, uav_budget, uav_power, eve_pos, eve_speed, eve_heading,
                       eve_fixed_heading, eve_waypoint, eve_hist, eve_estimate, eve_estimate_valid,
                       last_rate_mu, last_interference_w, obs, state)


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


@njit(cache=True, inline="always")
def _distance_m(ax, ay, az, bx, by, bz):
    return np.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)


@njit(cache=True)
def _step_one(b, actions, fp, ip, uav_box, eve_params, eve_waypoints, vessel_bank, motion_offset, shadow_offset,
              fading_offset, detect_offset, per_slot, uniforms, normals, slot, vessel_index, uav_pos, uav_flight_speed,
              uav_budget, uav_power, eve_pos, eve_speed, eve_heading, eve_fixed_heading, eve_waypoint, eve_hist,
              eve_estimate, eve_estimate_valid, last_rate_mu, last_interference_w, rate_mu, rate_eve,
              secrecy_eve, secrecy, secrecy_unclipped, energy_j, interference_w, violations, reward_terms,
              reward, obs, state):
    n_uavs, n_eves = ip[N_UAVS], ip[N_EVES]
    slot_s = fp[SLOT_S]
    n = slot[b] + 1
    # 1. actions clipped to [-1, 1] (validated before any copy is touched)
    # 2. the vessel advances to slot n (pre-integrated trajectory)
    v = vessel_index[b]
    mu_x, mu_y, mu_z = vessel_bank[v, n, 0], vessel_bank[v, n, 1], vessel_bank[v, n, 2]
    # 3. UAVs move inside their boxes; energy of the displacement actually flown (SPEC 4)
    total_energy = 0.0
    for u in range(n_uavs):
        ax = min(max(actions[b, u, 0], -1.0), 1.0)
        ay = min(max(actions[b, u, 1], -1.0), 1.0)
        az = min(max(actions[b, u, 2], -1.0), 1.0)
        hx, hy = horizontal_displacement_m(ax, ay, fp[MAX_SPEED_H], slot_s)
        vz = vertical_displacement_m(az, fp[MAX_SPEED_V], slot_s)
        old_x, old_y, old_z = uav_pos[b, u, 0], uav_pos[b, u, 1], uav_pos[b, u, 2]
        new_x = clip_to_box(old_x + hx, uav_box[u, 0, 0], uav_box[u, 1, 0])
        new_y = clip_to_box(old_y + hy, uav_box[u, 0, 1], uav_box[u, 1, 1])
        new_z = clip_to_box(old_z + vz, uav_box[u, 0, 2], uav_box[u, 1, 2])
        v_h = np.sqrt((new_x - old_x) ** 2 + (new_y - old_y) ** 2) / slot_s
        v_v = abs(new_z - old_z) / slot_s
        v_f = np.sqrt(v_h * v_h + v_v * v_v)
        p_fly = propulsion_power_w(v_h, fp[BLADE_W], fp[INDUCED_W], fp[TIP_SPEED], fp[INDUCED_V],
                                   fp[DRAG_RATIO], fp[AIR_DENSITY], fp[SOLIDITY], fp[ROTOR_AREA])
        energy_j[b, u] = slot_energy_j(p_fly, slot_s, fp[UAV_MASS], v_f, uav_flight_speed[b, u], new_z - old_z)
        total_energy += energy_j[b, u]
        uav_flight_speed[b, u] = v_f
        uav_pos[b, u, 0], uav_pos[b, u, 1], uav_pos[b, u, 2] = new_x, new_y, new_z
    # 4. Eves move: Gauss-Markov speed and heading, altitude band, distance to Alice, area
    for m in range(n_eves):
        pattern = int(eve_params[m, E_PATTERN])
        x, y, z = eve_pos[b, m, 0], eve_pos[b, m, 1], eve_pos[b, m, 2]
        if pattern != STATIC:
            noise = n * per_slot + motion_offset + 3 * m
            if pattern == WAYPOINTS:
                w = eve_waypoint[b, m]
                reach = max(WAYPOINT_REACHED_M, eve_speed[b, m] * slot_s)
                if np.hypot(eve_waypoints[m, w, 0] - x, eve_waypoints[m, w, 1] - y) <= reach:
                    eve_waypoint[b, m] = (w + 1) % int(eve_params[m, E_N_WAYPOINTS])
            tx, ty = _eve_target(b, m, eve_params, eve_waypoints, eve_waypoint, vessel_bank, v, n)
            mean = mean_heading_rad(pattern, x, y, tx, ty, eve_fixed_heading[b, m])
            memory = eve_params[m, E_MEMORY]
            speed = max(0.0, gauss_markov(eve_speed[b, m], eve_params[m, E_SPEED], memory,
                                          eve_params[m, E_SPEED_STD], normals[b, noise]))
            heading = next_heading_rad(eve_heading[b, m], mean, memory, eve_params[m, E_HEADING_STD],
                                       normals[b, noise + 1])
            eve_speed[b, m], eve_heading[b, m] = speed, heading
            x += speed * slot_s * np.cos(heading)
            y += speed * slot_s * np.sin(heading)
            z = min(max(z + eve_params[m, E_ALT_STD] * normals[b, noise + 2], eve_params[m, E_ALT_LOW]),
                    eve_params[m, E_ALT_HIGH])
        x, y = push_out_horizontally(x, y, z, uav_pos[b, 0, 0], uav_pos[b, 0, 1], uav_pos[b, 0, 2],
                                     fp[EVE_MIN_DISTANCE])
        eve_pos[b, m, 0] = min(max(x, eve_params[m, E_AREA_X0]), eve_params[m, E_AREA_X1])
        eve_pos[b, m, 1] = min(max(y, eve_params[m, E_AREA_Y0]), eve_params[m, E_AREA_Y1])
        eve_pos[b, m, 2] = z
    # 5. powers mapped onto [P_min, P_max] and capped by the remaining budget
    for u in range(n_uavs):
        p = min(max(actions[b, u, 3], -1.0), 1.0)
        power = transmit_power_w(p, fp[P_MIN_W], fp[P_MAX_W], uav_budget[b, u])
        uav_power[b, u] = power
        uav_budget[b, u] = max(uav_budget[b, u] - power, 0.0)
    # 6. shadowing and fading drawn; received powers at the MU (U2V) and at each Eve (U2U)
    gain = fp[ANTENNA_GAIN]
    signal_mu = 0.0
    jam_mu = 0.0
    for u in range(n_uavs):
        d = _distance_m(uav_pos[b, u, 0], uav_pos[b, u, 1], uav_pos[b, u, 2], mu_x, mu_y, mu_z)
        shadow = fp[SHADOW_STD] * normals[b, n * per_slot + shadow_offset + u]
        beta = loss_db_to_gain(u2v_path_loss_db(d, fp[REF_DISTANCE], fp[EXPONENT_INDEX], fp[OFFSET_DB], shadow))
        if ip[FADING]:
            f = n * per_slot + fading_offset + 2 * u
            beta *= rician_power_gain(fp[RICIAN_K], normals[b, f], normals[b, f + 1])
        received = uav_power[b, u] * gain * beta
        if u == 0:
            signal_mu = received
        else:
            jam_mu += received  # sum over all jammers (SPEC 3)
    rate_mu[b] = rate_bps_hz(signal_mu, jam_mu, fp[NOISE_W])
    worst = np.inf
    for m in range(n_eves):
        signal_eve = 0.0
        jam_eve = 0.0
        for u in range(n_uavs):
            d = _distance_m(uav_pos[b, u, 0], uav_pos[b, u, 1], uav_pos[b, u, 2],
                            eve_pos[b, m, 0], eve_pos[b, m, 1], eve_pos[b, m, 2])
            received = uav_power[b, u] * gain * free_space_gain(d, fp[CARRIER_HZ])
            if u == 0:
                signal_eve = received
            else:
                jam_eve += received
        rate_eve[b, m] = rate_bps_hz(signal_eve, jam_eve, fp[NOISE_W])
        secrecy_eve[b, m] = rate_mu[b] - rate_eve[b, m]
        worst = min(worst, secrecy_eve[b, m])
    secrecy_unclipped[b] = worst  # min over Eves (max-min secrecy)
    secrecy[b] = max(0.0, worst)  # = min_m [R_M - R_Em]^+
    interference_w[b] = jam_mu
    # 7. penalties (C5, C8) and the reward's weighted terms
    violations[b, 0] = rate_mu[b] <= fp[R_MIN]
    violations[b, 1] = jam_mu > fp[INTERFERENCE_MAX_W]
    reward_terms[b, 0] = fp[W_SECRECY] * fp[MU_SECRECY] * secrecy[b]
    reward_terms[b, 1] = -fp[W_ENERGY] * fp[MU_ENERGY] * total_energy
    reward_terms[b, 2] = -fp[MU_RATE] * rate_penalty(rate_mu[b], fp[R_MIN])
    reward_terms[b, 3] = -fp[MU_INTERFERENCE] * interference_penalty_db(jam_mu, fp[INTERFERENCE_MAX_W])
    reward[b] = reward_terms[b, 0] + reward_terms[b, 1] + reward_terms[b, 2] + reward_terms[b, 3]
    last_rate_mu[b] = rate_mu[b]
    last_interference_w[b] = jam_mu
    # 8. slot n's Eve observations, then everyone's observations
    slot[b] = n
    _observe_eves(b, n, fp, ip, uniforms, normals, detect_offset, per_slot, eve_pos, eve_hist, eve_estimate,
                  eve_estimate_valid)
    _write_observations(b, fp, ip, vessel_bank, vessel_index, slot, uav_pos, uav_budget, uav_power,
                        eve_hist, last_rate_mu, last_interference_w, obs, state)


def _step_batch(actions, fp, ip, uav_box, eve_params, eve_waypoints, vessel_bank, uniforms, normals,
                slot, vessel_index, uav_pos, uav_flight_speed, uav_budget, uav_power, eve_pos, eve_speed,
                eve_heading, eve_fixed_heading, eve_waypoint, eve_hist, eve_estimate, eve_estimate_valid,
                last_rate_mu, last_interference_w, rate_mu, rate_eve, secrecy_eve, secrecy, secrecy_unclipped,
                energy_j, interference_w, violations, reward_terms, reward, obs, state):
    """Advance every episode by one slot (SPEC 8, steps 1-8).

    Returns -1, or the flat index b * U + u of the first UAV whose action holds a
    NaN or infinity; in that case nothing has been changed.
    """
    bad = _first_invalid_action(actions)
    if bad >= 0:
        return bad
    motion, shadow, fading, detect, per_slot = normal_offsets(ip[N_UAVS], ip[N_EVES])
    for b in prange(actions.shape[0]):
        _step_one(b, actions, fp, ip, uav_box, eve_params, eve_waypoints, vessel_bank, motion, shadow, fading,
                  detect, per_slot, uniforms, normals, slot, vessel_index, uav_pos, uav_flight_speed, uav_budget, uav_power,
                  eve_pos, eve_speed, eve_heading, eve_fixed_heading, eve_waypoint, eve_hist, eve_estimate,
                  eve_estimate_valid, last_rate_mu, last_interference_w, rate_mu, rate_eve, secrecy_eve,
                  secrecy, secrecy_unclipped, energy_j, interference_w, violations, reward_terms, reward,
                  obs, state)
    return -1


def _draw_episodes(mask, generators, start_uniforms, normals, uniforms):
    """Every random draw of the episodes about to start in the copies with mask[b], each from
    its copy's own `numpy.random.Generator` (numba runs NumPy's own algorithms on its
    state, so the streams are NumPy's): the start uniforms, the standard normals, then
    the detection uniforms (the order `marjam.sim.simulator` documents)."""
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
    """The scenario's numbers as the kernel's parameter arrays.

    Returns (fp, ip, uav_box, uav_start, uav_start_random, eve_params, eve_waypoints).
    """
    from ..physics.eves import PATTERN_CODES

    s = scenario
    uavs = [s.alice] + (list(s.bobs) if s.jamming else [])
    prop = s.uav.propulsion
    c, u2v, r = s.constraints, s.channel.u2v, s.reward
    fp = np.zeros(N_FLOAT_PARAMS)
    fp[SLOT_S], fp[MAX_SPEED_H], fp[MAX_SPEED_V], fp[UAV_MASS] = (
        s.time.slot_s, s.uav.max_speed_h_mps, s.uav.max_speed_v_mps, s.uav.mass_kg)
    fp[BLADE_W:ROTOR_AREA + 1] = (prop.blade_profile_w, prop.induced_w, prop.tip_speed_mps,
                                  prop.induced_velocity_mps, prop.fuselage_drag_ratio, prop.air_density_kgpm3,
                                  prop.rotor_solidity, prop.rotor_area_m2)
    fp[P_MIN_W], fp[P_MAX_W], fp[P_TOTAL_W] = c.p_min_mw * 1e-3, c.p_max_mw * 1e-3, c.p_total_mw * 1e-3
    fp[R_MIN], fp[INTERFERENCE_MAX_W] = c.r_min, dbm_to_w(c.interference_max_dbm)
    fp[EVE_MIN_DISTANCE] = c.eve_min_distance_to_alice_m
    fp[CARRIER_HZ], fp[NOISE_W] = s.channel.carrier_hz, dbm_to_w(s.channel.noise_dbm)
    fp[ANTENNA_GAIN] = 10.0 ** (s.channel.antenna_gain_dbi / 10.0)
    fp[REF_DISTANCE], fp[EXPONENT_INDEX], fp[OFFSET_DB] = u2v.ref_distance_m, u2v.exponent_index, u2v.offset_db
    fp[SHADOW_STD], fp[RICIAN_K] = u2v.shadowing_std_db, u2v.rician_k
    fp[W_SECRECY], fp[W_ENERGY], fp[MU_SECRECY] = r.w_secrecy, r.w_energy, r.mu_secrecy
    fp[MU_ENERGY], fp[MU_RATE], fp[MU_INTERFERENCE] = r.mu_energy, r.mu_rate_penalty, r.mu_interference_penalty
    fp[DETECT_PROB], fp[EVE_NOISE_M] = s.observation.eve_detect_prob, s.observation.eve_position_noise_m
    fp[WORLD_LOW:WORLD_LOW + 3] = world_low_m
    fp[WORLD_HIGH:WORLD_HIGH + 3] = world_high_m

    ip = np.zeros(N_INT_PARAMS, dtype=np.int64)
    ip[SLOTS], ip[HISTORY], ip[N_UAVS], ip[N_EVES] = s.time.slots, s.observation.history, len(uavs), len(s.eves)
    ip[FADING], ip[VESSEL_BANK_SIZE] = int(u2v.small_scale_fading), vessel_bank_size

    uav_box = np.array([[a.box.min, a.box.max] for a in uavs], dtype=np.float64)
    uav_start_random = np.array([isinstance(a.start, str) for a in uavs])
    uav_start = np.array([(0.0, 0.0, 0.0) if isinstance(a.start, str) else a.start for a in uavs],
                         dtype=np.float64)

    n_waypoints = max([len(e.waypoints) for e in s.eves] + [1])
    eve_params = np.zeros((len(s.eves), N_EVE_PARAMS))
    eve_waypoints = np.zeros((len(s.eves), n_waypoints, 2))
    for m, e in enumerate(s.eves):
        ep = eve_params[m]
        ep[E_SPEED], ep[E_SPEED_STD], ep[E_HEADING_STD], ep[E_MEMORY] = (
            e.speed_mps, e.speed_std_mps, e.heading_std_rad, e.memory)
        ep[E_ALT_LOW], ep[E_ALT_HIGH], ep[E_ALT_STD] = e.altitude_m[0], e.altitude_m[1], e.altitude_std_m
        ep[E_AREA_X0], ep[E_AREA_Y0] = e.area.min
        ep[E_AREA_X1], ep[E_AREA_Y1] = e.area.max
        ep[E_START_X:E_START_Z + 1] = e.start
        ep[E_HEADING_IS_RANDOM] = float(isinstance(e.heading_rad, str))
        ep[E_HEADING_FIXED] = 0.0 if isinstance(e.heading_rad, str) else e.heading_rad
        ep[E_PATTERN] = PATTERN_CODES[e.pattern]
        ep[E_N_WAYPOINTS] = len(e.waypoints)
        if e.waypoints:
            eve_waypoints[m, :len(e.waypoints)] = e.waypoints
    return fp, ip, uav_box, uav_start, uav_start_random, eve_params, eve_waypoints
