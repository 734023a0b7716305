"""The offline upper bound: one episode's trajectories and powers optimised with hindsight.

A learned policy sees the Eves only through noisy, missing observations and
decides slot by slot.  With the whole episode known in advance - the Eve and
vessel (MU) trajectories of a recorded `marjam.episodes.Episode` - and
fading switched off, the best a controller could do is a finite-dimensional
optimisation problem; its optimum bounds (locally: see Limits) what any
policy could have earned in that episode, and the difference is the policy's
gap.

**The deterministic episode model.**  The slot physics of `marjam.sim.kernel`
(docs/MODEL.md, "Actions and hard constraints" to "Reward and penalties") with
the randomness removed: Rician gain at its mean (1, the LoS-only path, ``|C|^2 = beta``), shadowing 0 dB, each Eve at its recorded
position of every slot and the MU on its recorded trajectory.  Decision
variables: every UAV's position at slots 1 ... N (slot 0 is the recorded
start) and its transmit power per slot, in W.  Objective: the episode's
total reward, sum_n (w1 mu1 C_s - w2 mu2 sum_uav E - mu3 W1 - mu4 W2)
(docs/MODEL.md, "Reward and penalties").  Constraints, all hard:

* each UAV inside its box (C1, C3);
* per slot, horizontal displacement <= v_h_max * slot_s and vertical
  <= v_v_max * slot_s (docs/MODEL.md, "Actions and hard constraints");
* power in [P_min, P_max] and each UAV's episode total <= P_total (C6, C7);
* Alice at least ``eve_min_distance_to_alice_m`` from every Eve's recorded
  position, every slot (the security constraint).

Without jamming (``scenario.jamming`` false) only Alice is optimised; the
jammers neither transmit nor count energy, as in the kernel.

**Physics written once.**  The losses and energy are the numba-compiled
functions of `channels` and `energy`, and a slot's received powers, rates,
secrecy over the Eves and reward terms are `marjam.physics.slot.slot_outcome`,
the very function the step kernel calls; all are evaluated on torch tensors
by `marjam.physics.autograd.on_namespace`, so autograd gives the exact
gradient of the formulas the simulator steps.  `actions_for` turns a
solution back into simulator actions: replayed in a `BatchedSimulator` with
fading off, shadowing 0 and static Eves it earns the same total reward
(tests/analysis/test_upper_bound.py checks it).

**Solver.**  An augmented Lagrangian (Powell-Hestenes-Rockafellar, for the
inequalities) whose inner problems scipy's L-BFGS-B solves, with the boxes
and the power range as its bounds and the gradient from torch autograd.
Three devices make it find good optima, each measured to matter
(benchmarks/README.md, "Design choices, measured"):

* powers travel through an exponential map (the rates are logarithmic in
  power and a jammer's best power can be 1e-6 of P_max; with a linear power
  variable the jammers of `extended` never left their starts);
* each search's first rounds (`SMOOTHING_SCHEDULE`) optimise a smoothed
  secrecy - a softplus for the clip at 0 and a soft minimum over the Eves,
  at falling temperatures - so that slots with C_s = 0 and the Eves not
  currently the worst still pass a gradient; its later rounds optimise the
  exact reward;
* up to `SEARCHES` searches, each from the best point so far with its powers
  half its own, half the budget spread evenly: a silent slot (a budget spent
  early) passes no gradient to a jammer, which then never comes back to its
  Eve.

After every round the iterate is repaired (the UAVs fly the simulator's own
dynamics towards it, powers are scaled into the budget) and evaluated
exactly; the best repaired point that is feasible (every constraint to
`FEASIBILITY_TOLERANCE`, relative to its scale) is kept.

**A bound, not an improvement of one policy.**  A non-convex problem's local
optimum depends on where the search starts (benchmarks/README.md, "The
offline upper bound", measures how much).  So every episode is searched from several warm starts (`warm_starts`):
its own trajectory, the heuristic's, greedy's and hover's episodes at its seed,
and `RANDOM_STARTS` random policies' (none of these depends on which method's
episode was given), and the bound is the best optimum of them all, never below
the episode's own score.  The starts are searched at once: each start's
L-BFGS-B runs in a thread of its own, with its own line search and stopping,
and the threads' evaluations are made together in one batched torch call
(`_Lockstep`), since torch's per-call cost dominates at these sizes; `upper_bounds` batches many episodes the
same way.  From round `RACE_FROM_ROUND` on, a start more than `RACE_MARGIN`
behind its episode's best is dropped.  `cache`, a folder, keeps each episode's
bound by `episode_key` (the scenario's content, the Eve and MU tracks and the
UAVs' starts, to `KEY_RESOLUTION_M`), with the trajectories it has started from: another method's
episode of the same seed is then only searched from its own trajectory, and
the higher of the two is every method's bound.  `marjam report` keeps its
bounds in ``report/upper_bounds/``.

scipy's SLSQP and trust-constr were tried first: SLSQP's dense subproblem
(800 variables on `approach`; its cost grows as the cube of the size, and
`extended` has 1600) was far slower and reached a lower reward, and
trust-constr did not reach feasibility (benchmarks/README.md, "Design choices, measured").

**Limits.**  The problem is non-convex (the secrecy rate, the max/min over
Eves, the penalty kinks), so the optimum is local: the best of the warm
starts' optima, not a certified global optimum (benchmarks/README.md, "The
offline upper bound", measures how far apart the starts end and how the best
grows with the iterations).  Rows of a batch are solved independently, but
floating-point sums over a batch can round differently from one row alone, so
an episode bounded in another batch can end at a slightly different optimum.  The
Eves' recorded trajectories are fixed: a policy's own moves can have pushed
an Eve (the security push-out), which the model does not redo; and the start
is scored under the deterministic model, not with the fading and shadowing
it was recorded under.  A start with a power below P_min (the simulator's
budget cap allows one in the slot that spends the budget) counts as
infeasible when P_min > 0.
"""

import hashlib
import sys
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import fmin_l_bfgs_b

from ..files import content_digest, read_json, write_json
from ..physics.autograd import on_namespace
from ..physics.channels import free_space_gain, loss_db_to_gain, u2v_path_loss_db
from ..physics.energy import propulsion_power_w, slot_energy_j
from ..physics.slot import slot_outcome
from ..physics.uav import clip_to_box, norm_clip_scale, power_action_for
from ..scenario import load_scenario
from ..sim.kernel import Params, pack_parameters
from ..sim.layout import uav_names, world_bounds
from .results import BOUND_SOLVER_VERSION

__all__ = ["FEASIBILITY_TOLERANCE", "KEY_RESOLUTION_M", "UpperBound", "actions_for", "constraint_violations", "deterministic_objective",
           "episode_key", "planner_episodes", "upper_bound", "upper_bounds", "warm_starts"]

FEASIBILITY_TOLERANCE = 1e-6
"""Largest constraint violation, relative to the constraint's own scale, a solution may keep."""
DEFAULT_MAX_ITERATIONS = 1000
"""L-BFGS-B iterations of each warm start, over all its rounds and searches, unless told otherwise
(benchmarks/README.md, "The offline upper bound", has how the bound grows with them)."""
INNER_ITERATIONS = 200
"""L-BFGS-B iterations per augmented-Lagrangian round, at most (fewer, longer rounds reached the
higher bounds: benchmarks/README.md, "The offline upper bound")."""
EVALUATIONS_PER_ITERATION = 1.5
"""A round's evaluations per row, at most, per iteration it may take: the rows of a batch then end
their rounds together, so that none waits long for the slowest line searches."""
INITIAL_PENALTY = 1e3
"""rho of the first round (constraints are scaled to order 1); x10 while the violation shrinks slowly."""
STALL_GAIN = 1e-4
"""An exact round that raises the best feasible total reward by less than this fraction ends the search."""
SEARCHES = 10
"""Searches at most per warm start: the first from the start, each later one from its best so far."""
SEARCH_GAIN = 1e-3
"""A search that raises a warm start's best total reward by less than this fraction is its last."""
RACE_MARGIN = 0.02
"""From round `RACE_FROM_ROUND` on, a warm start whose best is this fraction of its episode's
leader's below it is dropped: the later rounds refine the leaders alone."""
RACE_FROM_ROUND = 3
"""The first round after which the race drops starts (the third smoothing temperature, 1 bit/s/Hz;
benchmarks/README.md, "The offline upper bound", measures what dropping them this early costs)."""
RANDOM_STARTS = 2
"""Random policies' episodes among the warm starts (`warm_starts`)."""
CACHE_VERSION = BOUND_SOLVER_VERSION
"""Part of every cache key (`episode_key`): raised (in `marjam.analysis.results`) when the solver
changes what it finds."""
POWER_EPS = 1e-6
"""Smallest step of the power variable's exponential map, as a fraction of P_max - P_min (see `_Problem`)."""
SMOOTHING_SCHEDULE = (10.0, 3.0, 1.0, 0.3, 0.1, 0.03, 0.01)
"""Temperatures (bit/s/Hz) of the first rounds' smoothed secrecy; the rounds after optimise the exact reward."""
_TINY_M2 = 1e-30  # under square roots: the gradient of |d| at d = 0 is 0, not NaN

# The shared physics, on torch tensors.
_u2v_path_loss_db = on_namespace(u2v_path_loss_db)
_loss_db_to_gain = on_namespace(loss_db_to_gain)
_free_space_gain = on_namespace(free_space_gain)
_propulsion_power_w = on_namespace(propulsion_power_w)
_slot_energy_j = on_namespace(slot_energy_j)
_slot_outcome = on_namespace(slot_outcome)


@dataclass(frozen=True)
class _Model:
    """The fixed data of R deterministic episodes of one scenario, a row each (a row per warm
    start when several are searched at once): the scenario's numbers and each recording's
    starts, Eve and MU trajectories.  Shapes: R rows, N slots, U UAVs, M Eves."""

    params: Params  # the scenario's numbers, as the step kernel reads them
    agents: tuple
    box_m: np.ndarray  # [U, 2, 3] min, max
    start_m: np.ndarray  # [R, U, 3] positions at slot 0
    eve_m: np.ndarray  # [R, N, M, 3] Eve positions at slots 1 ... N
    mu_m: np.ndarray  # [R, N, 3] MU positions at slots 1 ... N

    @property
    def rows(self):
        return self.eve_m.shape[0]

    @property
    def slots(self):
        return self.eve_m.shape[1]

    @property
    def n_uavs(self):
        return self.box_m.shape[0]

    @property
    def n_eves(self):
        return self.eve_m.shape[2]

    def take(self, rows):
        """The model of the given rows (indices), in their order."""
        rows = np.asarray(rows, dtype=int)
        return replace(self, start_m=self.start_m[rows], eve_m=self.eve_m[rows], mu_m=self.mu_m[rows])


def _model(scenario, episode):
    s = load_scenario(scenario)
    params = pack_parameters(s, *world_bounds(s), s.vessel.bank_size)
    agents = tuple(uav_names(s))
    n, m = s.time.slots, s.n_eves
    expected = {"uav_pos": (n + 1, len(agents), 3), "eve_pos": (n + 1, m, 3), "mu_pos": (n + 1, 3),
                "uav_power_w": (n, len(agents))}
    for name, shape in expected.items():
        got = np.shape(episode.arrays.get(name))
        if got != shape:
            raise ValueError(f"episode array {name} has shape {got}, the scenario {s.name!r} "
                             f"({n} slots, UAVs {list(agents)}, {m} Eves) needs {shape}")
    if list(episode.agents) != list(agents):
        raise ValueError(f"episode UAVs {episode.agents} differ from the scenario's {list(agents)}")
    return _Model(params, agents, params.uav_box_m, np.array(episode.uav_pos[:1], dtype=np.float64),
                  np.array(episode.eve_pos[None, 1:], dtype=np.float64),
                  np.array(episode.mu_pos[None, 1:], dtype=np.float64))


def _stack(models):
    """One model whose rows are the given one-row models' (of one scenario)."""
    return replace(models[0], start_m=np.concatenate([m.start_m for m in models]),
                   eve_m=np.concatenate([m.eve_m for m in models]), mu_m=np.concatenate([m.mu_m for m in models]))


def _safe_norm(squared):
    return torch.sqrt(squared + _TINY_M2)


def _per_slot(term):
    """A reward term of `slot_outcome` ([B, N, 1], or a plain number without jammers) as [B, N]."""
    term = torch.as_tensor(term)
    return term[..., 0] if term.ndim else term


def _slot_terms(model, positions_m, powers_w, smoothing=0.0):
    """Per-slot terms of the model's B = R rows, in torch (differentiable): a candidate
    solution of each row's episode.

    positions_m [B, N + 1, U, 3] (row 0: the start), powers_w [B, N, U].  Returns a dict of
    tensors: ``reward`` [B, N], ``secrecy`` [B, N] (C_s, bit/s/Hz), ``energy_j`` [B, N, U],
    ``rate_mu`` [B, N] and ``rate_eve`` [B, N, M], each as the kernel's step computes it with
    fading and shadowing off.  A `smoothing` temperature > 0
    (bit/s/Hz) replaces C_s = max(0, min_m (R_M - R_Em)) by tau softplus(softmin_tau / tau),
    an upper approximation within about tau (log M + log 2) that passes a gradient
    everywhere; 0 gives the exact reward.
    """
    params = model.params
    slot_s = params.slot_s
    # 3. displacement flown and the energy of the slot (docs/MODEL.md, "UAV energy")
    step = positions_m[:, 1:] - positions_m[:, :-1]  # [B, N, U, 3]
    horizontal2 = step[..., 0] ** 2 + step[..., 1] ** 2
    v_h = _safe_norm(horizontal2) / slot_s
    v_f = _safe_norm(horizontal2 + step[..., 2] ** 2) / slot_s
    v_f_previous = torch.cat([torch.zeros_like(v_f[:, :1]), v_f[:, :-1]], dim=1)
    p_fly = _propulsion_power_w(v_h, params.blade_profile_w, params.induced_w, params.tip_speed_mps,
                                params.induced_velocity_mps, params.fuselage_drag_ratio, params.air_density_kgpm3,
                                params.rotor_solidity, params.rotor_area_m2)
    energy_j = _slot_energy_j(p_fly, slot_s, params.uav_mass_kg, v_f, v_f_previous, step[..., 2])
    # 6. link gains: U2V (mean fading gain 1, no shadowing) and U2U; then the slot's outcome, as the kernel's
    uav = positions_m[:, 1:]  # [B, N, U, 3]
    mu = torch.as_tensor(model.mu_m, dtype=uav.dtype)
    eve = torch.as_tensor(model.eve_m, dtype=uav.dtype)
    d_mu = _safe_norm(((uav - mu[:, :, None, :]) ** 2).sum(-1))  # [B, N, U]
    u2v_gain = _loss_db_to_gain(_u2v_path_loss_db(d_mu, params.ref_distance_m, params.exponent_index,
                                                  params.offset_db, 0.0))
    d_eve = _safe_norm(((uav[:, :, :, None, :] - eve[:, :, None, :, :]) ** 2).sum(-1))  # [B, N, U, M]
    u2u_gain = _free_space_gain(d_eve, params.carrier_hz)
    # The Eves ride along the batch axes: entry [b, n, m] of the outcome is slot n against Eve m alone
    # (slot_outcome's own loop over the Eves runs once), so the smoothed rounds see every Eve's
    # R_M - R_Em and autograd sums each link's gradient over the Eves in one reduction.
    batch = positions_m.shape[0]
    rate_eve = torch.empty((batch, model.slots, model.n_eves, 1), dtype=uav.dtype)
    outcome = _slot_outcome(..., powers_w[:, :, None, :], u2v_gain[:, :, None, :],
                            u2u_gain.transpose(2, 3)[..., None], energy_j.sum(-1)[..., None], params, rate_eve,
                            torch.empty_like(rate_eve))
    # 7. penalties and reward (docs/MODEL.md, "Reward and penalties"), the secrecy over the Eves
    # smoothed or exact
    if smoothing > 0:
        worst = -smoothing * torch.logsumexp(-outcome.secrecy_unclipped / smoothing, -1)
        secrecy = smoothing * torch.nn.functional.softplus(worst / smoothing)
    else:
        secrecy = outcome.secrecy.amin(-1)  # C_s = min_m [R_M - R_Em]^+
    reward = (params.w_secrecy * params.mu_secrecy * secrecy + _per_slot(outcome.energy_term)
              + _per_slot(outcome.rate_term) + _per_slot(outcome.interference_term))
    return {"reward": reward, "secrecy": secrecy, "energy_j": energy_j, "rate_mu": outcome.rate_mu[..., 0],
            "rate_eve": rate_eve[..., 0]}


def _totals(model, positions_m, powers_w):
    """Total reward, secrecy and energy of a solution of each of the model's rows ([R, N + 1, U, 3] m,
    [R, N, U] W): a list of R dicts."""
    with torch.no_grad():
        terms = _slot_terms(model, torch.as_tensor(np.asarray(positions_m), dtype=torch.float64),
                            torch.as_tensor(np.asarray(powers_w), dtype=torch.float64))
    rewards, secrecy, energy = (terms[k].reshape(len(terms[k]), -1).sum(-1).tolist()
                                for k in ("reward", "secrecy", "energy_j"))
    return [{"total_reward": r, "total_secrecy_rate": c, "total_energy_j": e}
            for r, c, e in zip(rewards, secrecy, energy)]


def deterministic_objective(scenario, episode):
    """The recorded trajectory and powers of `episode` under the deterministic model (fading and
    shadowing off, the recorded Eve and MU trajectories).

    Returns ``total_reward`` (sum over the N slots of the reward of
    docs/MODEL.md, "Reward and penalties", no unit),
    ``total_secrecy_rate`` (sum_n C_s, bit/s/Hz) and ``total_energy_j`` (propulsion energy of
    every UAV taking part, J).  For an episode recorded with fading off, shadowing 0 and
    static Eves this is the simulator's own total reward."""
    model = _model(scenario, episode)
    return _totals(model, episode.uav_pos[None], episode.uav_power_w[None])[0]


def constraint_violations(scenario, episode, positions_m=None, powers_w=None):
    """How far a trajectory breaks each hard constraint of the deterministic model, each relative
    to its own scale (0 where it holds): a dict of name -> largest violation.

    ``box`` (m outside the box / the box's size on that axis), ``speed_h`` and ``speed_v``
    (excess displacement / the slot's reach), ``power`` (W outside [P_min, P_max] / P_max),
    ``budget`` (excess episode power / P_total), ``eve_distance`` (shortfall / the minimum
    distance).  `positions_m` [N + 1, U, 3] and `powers_w` [N, U] default to the episode's own."""
    model = _model(scenario, episode)
    return _violations(model, episode.uav_pos if positions_m is None else positions_m,
                       episode.uav_power_w if powers_w is None else powers_w)


def _violations(model, positions_m, powers_w, row=0):
    """`constraint_violations` of one solution of the model's row `row`."""
    params = model.params
    pos, power = np.asarray(positions_m, dtype=np.float64), np.asarray(powers_w, dtype=np.float64)
    lo, hi = model.box_m[:, 0], model.box_m[:, 1]
    size = np.maximum(hi - lo, 1.0)
    reach_h = params.max_speed_h_mps * params.slot_s
    reach_v = params.max_speed_v_mps * params.slot_s
    step = np.diff(pos, axis=0)
    p_min, p_max, p_total = params.p_min_w, params.p_max_w, params.p_total_w
    d_min = params.eve_min_distance_m
    d_eve = np.linalg.norm(pos[1:, 0, None, :] - model.eve_m[row], axis=-1)
    parts = {
        "box": np.maximum(np.maximum(lo - pos, pos - hi) / size, 0.0),
        "speed_h": np.maximum(np.hypot(step[..., 0], step[..., 1]) - reach_h, 0.0) / max(reach_h, 1.0),
        "speed_v": np.maximum(np.abs(step[..., 2]) - reach_v, 0.0) / max(reach_v, 1.0),
        "power": np.maximum(np.maximum(p_min - power, power - p_max), 0.0) / max(p_max, 1e-12),
        "budget": np.maximum(power.sum(axis=0) - p_total, 0.0) / max(p_total, 1e-12),
        "eve_distance": np.maximum(d_min - d_eve, 0.0) / max(d_min, 1.0),
    }
    return {name: float(v.max(initial=0.0)) for name, v in parts.items()}


def actions_for(scenario, positions_m, powers_w):
    """The simulator actions ``[N, U, 4]`` (``[dx, dy, dz, p]`` in [-1, 1]) that fly the
    trajectory `positions_m` [N + 1, U, 3] (m, row 0 the start) and transmit `powers_w` [N, U] (W):
    the displacement and power maps of docs/MODEL.md, "Actions and hard constraints", inverted.
    A feasible trajectory replayed in a `BatchedSimulator` started at row 0 flies exactly these
    positions."""
    s = load_scenario(scenario)
    pos, power = np.asarray(positions_m, dtype=np.float64), np.asarray(powers_w, dtype=np.float64)
    step = np.diff(pos, axis=0)
    reach_h, reach_v = s.uav.max_speed_h_mps * s.time.slot_s, s.uav.max_speed_v_mps * s.time.slot_s
    actions = np.zeros((*power.shape, 4))
    actions[..., 0:2] = step[..., 0:2] / reach_h if reach_h > 0 else 0.0
    actions[..., 2] = step[..., 2] / reach_v if reach_v > 0 else 0.0
    c = s.constraints
    actions[..., 3] = power_action_for(power, c.p_min_mw * 1e-3, c.p_max_mw * 1e-3)
    return np.clip(actions, -1.0, 1.0)


@dataclass
class UpperBound:
    """The best optimum of one deterministic episode over its warm starts, and the episode's own
    score against it."""

    total_reward: float
    """Total reward of the optimum over the N slots (docs/MODEL.md, "Reward and penalties"; no unit)."""
    total_secrecy_rate: float
    """sum_n C_s of the optimum, bit/s/Hz."""
    total_energy_j: float
    """Propulsion energy of every UAV at the optimum, J."""
    start: dict
    """`deterministic_objective` of the episode the bound was asked for (the policy's own trajectory)."""
    gap: float
    """total_reward minus the start's total reward (>= 0): what hindsight gains over the policy."""
    positions_m: np.ndarray = field(repr=False)
    """[N + 1, U, 3] UAV positions, m (row 0: the recorded start), UAVs in `agents` order."""
    powers_w: np.ndarray = field(repr=False)
    """[N, U] transmit powers of slots 1 ... N, W."""
    agents: list
    """UAV names, in the order of the arrays."""
    max_constraint_violation: float
    """Largest violation of any hard constraint, relative to its scale (`constraint_violations`)."""
    iterations: int
    """L-BFGS-B iterations run, over all searches and rounds (0 when the bound came from the cache)."""
    wall_s: float
    """Wall-clock time of the optimisation, s."""
    improved: bool
    """Whether a feasible point better than the start was found (False: the start is returned)."""
    message: str
    """The optimiser's own account of how it stopped."""
    warm_start: str = "own"
    """The warm start the optimum was reached from (see `warm_starts`)."""
    warm_starts: dict = field(default_factory=dict)
    """{warm start: the best feasible total reward reached from it, None if none}, every start tried for this episode."""
    key: str = ""
    """The episode's identity in the cache (`episode_key`)."""

    def to_dict(self):
        """Every field as JSON-serialisable Python values (arrays as nested lists), units in the key names."""
        out = asdict(self)
        out["positions_m"] = self.positions_m.tolist()
        out["powers_w"] = self.powers_w.tolist()
        return out


class _Problem:
    """The model's B = R rows (episodes, or one episode's warm starts) as the optimiser sees them,
    solved as one problem (their objectives are summed, so each keeps its own optimum; batching
    them shares torch's per-call cost, which dominates at these sizes): x = B rows, each [positions
    of slots 1 ... N, m (N U 3 entries); power variables y (N U, see `_fraction`)], objective the
    negated total reward, box and power range as bounds, the other constraints as c(x) >= 0,
    each scaled to order 1."""

    def __init__(self, model):
        params = model.params
        self.model, self.batch = model, model.rows
        self.n, self.u = model.slots, model.n_uavs
        self.n_pos = self.n * self.u * 3
        self.width = self.n_pos + self.n * self.u  # variables per row
        self.reach_h_m = params.max_speed_h_mps * params.slot_s
        self.reach_v_m = params.max_speed_v_mps * params.slot_s
        self.p_min_mw, self.p_max_mw, self.p_total_mw = params.p_min_w * 1e3, params.p_max_w * 1e3, params.p_total_w * 1e3
        self.d_min_m = params.eve_min_distance_m
        self.start = torch.as_tensor(model.start_m, dtype=torch.float64)
        self.eve = torch.as_tensor(model.eve_m, dtype=torch.float64)

    # Powers travel as y in [log eps, 0], P = P_min + (P_max - P_min) (e^y - eps) / (1 - eps): the
    # rates are logarithmic in power, and a jammer's best power can be 1e-6 of P_max, so a
    # linear power variable would be far stiffer than the positions (measured: L-BFGS-B then
    # left the jammers where they started).  P = P_min exactly at the lower bound.
    def _fraction(self, y):
        """(P - P_min) / (P_max - P_min) of a power variable y in [log eps, 0]."""
        return (np.exp(y) - POWER_EPS) / (1.0 - POWER_EPS)

    def pack(self, positions_m, powers_w):
        """Rows [B, width] of solutions [B, N + 1, U, 3] m and [B, N, U] W."""
        span = max(self.p_max_mw - self.p_min_mw, 1e-300)
        fraction = np.clip((np.asarray(powers_w, dtype=np.float64) * 1e3 - self.p_min_mw) / span, 0.0, 1.0)
        y = np.log(POWER_EPS + fraction * (1.0 - POWER_EPS))
        positions = np.asarray(positions_m, dtype=np.float64)[:, 1:]
        return np.concatenate([positions.reshape(len(y), -1), y.reshape(len(y), -1)], axis=1)

    def unpack(self, rows):
        """(positions [B, N + 1, U, 3] m, powers [B, N, U] W) of rows [B, width]."""
        rows = np.asarray(rows).reshape(-1, self.width)
        start = self.model.start_m[:, None]
        positions = np.concatenate([start, rows[:, :self.n_pos].reshape(-1, self.n, self.u, 3)], axis=1)
        y = rows[:, self.n_pos:].reshape(-1, self.n, self.u)
        powers_mw = self.p_min_mw + (self.p_max_mw - self.p_min_mw) * self._fraction(y)
        return positions, np.clip(powers_mw, self.p_min_mw, self.p_max_mw) * 1e-3

    def bounds(self):
        lo = np.broadcast_to(self.model.box_m[:, 0], (self.n, self.u, 3)).ravel()
        hi = np.broadcast_to(self.model.box_m[:, 1], (self.n, self.u, 3)).ravel()
        n_power = self.n * self.u
        row_lo = np.concatenate([lo, np.full(n_power, np.log(POWER_EPS))])
        row_hi = np.concatenate([hi, np.zeros(n_power)])
        return np.tile(row_lo, self.batch), np.tile(row_hi, self.batch)

    def _split(self, xt):
        rows = xt.reshape(self.batch, self.width)
        start = self.start[:, None]
        positions = torch.cat([start, rows[:, :self.n_pos].reshape(self.batch, self.n, self.u, 3)], dim=1)
        fraction = (torch.exp(rows[:, self.n_pos:].reshape(self.batch, self.n, self.u)) - POWER_EPS) / (1.0 - POWER_EPS)
        return positions, self.p_min_mw + (self.p_max_mw - self.p_min_mw) * fraction

    def constraints(self, positions_m, powers_mw):
        """c >= 0, [B, C]: horizontal and vertical reach per slot and UAV, budget per UAV, Eve distance."""
        batch = len(positions_m)
        step = positions_m[:, 1:] - positions_m[:, :-1]
        parts = [1.0 - (step[..., 0] ** 2 + step[..., 1] ** 2).reshape(batch, -1) / max(self.reach_h_m, 1e-9) ** 2,
                 1.0 - step[..., 2].reshape(batch, -1) / max(self.reach_v_m, 1e-9),
                 1.0 + step[..., 2].reshape(batch, -1) / max(self.reach_v_m, 1e-9),
                 1.0 - powers_mw.sum(1) / max(self.p_total_mw, 1e-9)]
        if self.d_min_m > 0:
            distance2 = ((positions_m[:, 1:, 0, None, :] - self.eve) ** 2).sum(-1)
            parts.append(distance2.reshape(batch, -1) / self.d_min_m ** 2 - 1.0)
        return torch.cat(parts, dim=1)

    def lagrangians(self, x, multipliers, penalty, smoothing):
        """Each row's augmented Lagrangian (Powell-Hestenes-Rockafellar, inequalities) and its
        gradient: -total reward + sum_i psi(c_i), psi = -lambda c + rho/2 c^2 while c < lambda /
        rho, else -lambda^2 / (2 rho).  multipliers [B, C], penalty [B, 1]; returns (values [B],
        gradients [B, width]) - each row's gradient is its own value's, the rows being independent."""
        xt = torch.tensor(x, dtype=torch.float64, requires_grad=True)
        positions, powers_mw = self._split(xt)
        loss = -_slot_terms(self.model, positions, powers_mw * 1e-3, smoothing)["reward"].sum(-1)
        c = self.constraints(positions, powers_mw)
        active = c < multipliers / penalty
        loss = loss + torch.where(active, -multipliers * c + 0.5 * penalty * c * c,
                                  -multipliers ** 2 / (2.0 * penalty)).sum(-1)
        (gradient,) = torch.autograd.grad(loss.sum(), xt)
        return loss.detach().numpy(), gradient.numpy().reshape(self.batch, self.width)

    def constraint_values(self, x):
        """c of every row, [B, C]."""
        with torch.no_grad():
            return self.constraints(*self._split(torch.as_tensor(x, dtype=torch.float64))).numpy()

    def repair(self, x):
        """Points of the rows' neighbourhood that keep the box, reach and budget exactly: the UAVs
        fly the dynamics of docs/MODEL.md, "Actions and hard constraints", towards each row's positions
        (steps clipped to the reach, then to the box, as the simulator does), powers clipped to their range and scaled into the budget.
        Returns (positions [B, N + 1, U, 3] m, powers [B, N, U] W)."""
        target, powers = self.unpack(x)
        lo, hi = self.model.box_m[:, 0], self.model.box_m[:, 1]
        flown = target.copy()
        for n in range(1, flown.shape[1]):
            step = target[:, n] - flown[:, n - 1]
            step[..., :2] *= norm_clip_scale(np.hypot(step[..., 0], step[..., 1]), self.reach_h_m, 1.0)[..., None]
            step[..., 2] = np.clip(step[..., 2], -self.reach_v_m, self.reach_v_m)
            flown[:, n] = clip_to_box(flown[:, n - 1] + step, lo, hi)
        powers = np.clip(powers, self.p_min_mw * 1e-3, self.p_max_mw * 1e-3)
        spent = powers.sum(axis=1, keepdims=True)  # [B, 1, U]
        budget = self.p_total_mw * 1e-3
        return flown, powers * np.where(spent > budget, budget / np.maximum(spent, 1e-300), 1.0)


@dataclass
class _Candidate:
    """The best point one warm start of one episode (`group`) has reached so far."""

    label: str
    group: int
    positions_m: np.ndarray
    powers_w: np.ndarray
    totals: dict
    violation: float
    improved: bool = False


class _Lockstep:
    """The rows' L-BFGS-B runs, one per thread, each with its own line search and stopping,
    evaluated together: a run asking for its Lagrangian waits until every run still going has
    asked, and the last to ask evaluates them all in one batched call.  A row's path is so its
    own - the same in any batch, as if it were solved alone - while torch's per-call cost, which
    dominates at these sizes, is paid once per batch."""

    def __init__(self, model, multipliers, penalty, smoothing):
        self.model, self.multipliers, self.penalty, self.smoothing = model, multipliers, penalty, smoothing
        self.condition = threading.Condition()
        self.running = set(range(model.rows))
        self.asked, self.answers, self.problems = {}, {}, {}

    def _evaluate(self):
        rows = sorted(self.asked)
        problem = self.problems.get(tuple(rows))
        if problem is None:
            problem = self.problems[tuple(rows)] = _Problem(self.model.take(rows))
        try:
            values, gradients = problem.lagrangians(np.concatenate([self.asked[b] for b in rows]),
                                                    torch.as_tensor(self.multipliers[rows]),
                                                    torch.as_tensor(self.penalty[rows, None]), self.smoothing)
            answers = [(values[i], gradients[i]) for i in range(len(rows))]
        except Exception as exc:  # noqa: BLE001 - every waiting run gets it, so that none waits for ever
            answers = [exc] * len(rows)
        self.answers.update(zip(rows, answers))
        self.asked.clear()
        self.condition.notify_all()

    def lagrangian(self, x, row):
        with self.condition:
            self.asked[row] = x
            if len(self.asked) == len(self.running):
                self._evaluate()
            while row not in self.answers:
                self.condition.wait()
            answer = self.answers.pop(row)
        if isinstance(answer, Exception):
            raise answer
        return answer

    def finished(self, row):
        with self.condition:
            self.running.discard(row)
            if self.asked and len(self.asked) == len(self.running):
                self._evaluate()

    def solve(self, x, bounds, max_iterations):
        """Each row's L-BFGS-B run from x [B, width], row b for at most max_iterations[b]
        iterations: (solutions [B, width], [scipy's info per row])."""
        solved, infos = np.empty_like(x), [None] * len(x)
        failures = []

        def run(row):
            try:
                solved[row], _, infos[row] = fmin_l_bfgs_b(
                    self.lagrangian, x[row], args=(row,), bounds=bounds, m=20, factr=10.0, pgtol=1e-9,
                    maxiter=max_iterations[row], maxfun=int(EVALUATIONS_PER_ITERATION * max_iterations[row]) + 1)
            except BaseException as exc:  # noqa: BLE001 - raised again below, in the caller's thread
                failures.append(exc)
            finally:
                self.finished(row)

        threads = [threading.Thread(target=run, args=(row,)) for row in range(len(x))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        if failures:
            raise failures[0]
        return solved, infos


def _anneal(model, candidates, rows, budgets, progress, label):
    """One augmented-Lagrangian search of every candidate (candidate b on the model's row b),
    from rows [B, width]: the smoothed rounds, then exact rounds until each stalls or its
    iterations (budgets[b]) run out (a row that has ended leaves the batch).  Each row is solved
    as if alone (`_Lockstep`).  Each candidate keeps its best feasible repaired point; returns
    (the rows whose search raised their best, iterations each row used, how the last round
    stopped)."""
    batch = len(candidates)
    problem = _Problem(model)
    lo, hi = problem.bounds()
    x = np.clip(rows.ravel(), lo, hi).reshape(batch, -1)
    multipliers = problem.constraint_values(x.ravel()) * 0.0
    penalty = np.full(batch, INITIAL_PENALTY)
    previous_violation = np.full(batch, np.inf)
    before = np.array([c.totals["total_reward"] for c in candidates])
    row_bounds = list(zip(lo[:problem.width], hi[:problem.width]))
    used = np.zeros(batch, dtype=int)
    active = np.flatnonzero(used < budgets)
    rounds, message = 0, "iteration limit reached"
    while len(active):
        smoothing = SMOOTHING_SCHEDULE[rounds] if rounds < len(SMOOTHING_SCHEDULE) else 0.0
        rounds += 1
        sub_model = model.take(active)
        sub = _Problem(sub_model)
        solved, infos = _Lockstep(sub_model, multipliers[active], penalty[active], smoothing).solve(
            x[active], row_bounds, np.minimum(INNER_ITERATIONS, budgets[active] - used[active]))
        used[active] += [info["nit"] for info in infos]
        x[active] = solved
        c = sub.constraint_values(solved.ravel())
        violation = np.maximum(0.0, -c.min(axis=1))
        multipliers[active] = np.maximum(0.0, multipliers[active] - penalty[active, None] * c)
        positions, powers = sub.repair(solved)
        totals = _totals(sub_model, positions, powers)
        ended = []
        for i, b in enumerate(active):
            candidate, info = candidates[b], infos[i]
            repaired_violation = max(_violations(sub_model, positions[i], powers[i], i).values())
            feasible = repaired_violation <= FEASIBILITY_TOLERANCE
            gain = totals[i]["total_reward"] - candidate.totals["total_reward"]
            if feasible and gain > 0:
                candidates[b] = replace(candidate, positions_m=positions[i], powers_w=powers[i], totals=totals[i],
                                        violation=repaired_violation, improved=True)
            stalled = feasible and gain < STALL_GAIN * max(1.0, abs(candidates[b].totals["total_reward"]))
            if smoothing == 0.0 and (info["nit"] == 0 or stalled or (info["warnflag"] == 0
                                                                     and violation[i] <= FEASIBILITY_TOLERANCE)):
                ended.append(b)
                message = "converged" if info["warnflag"] == 0 else f"stalled (last round: {info['task']})"
            elif violation[i] > FEASIBILITY_TOLERANCE and violation[i] > 0.25 * previous_violation[b]:
                penalty[b] *= 10.0
            previous_violation[b] = violation[i]
        if rounds >= RACE_FROM_ROUND:  # the race: a start far behind its episode's leader leaves
            ended += [b for b in active if b not in ended and _behind(candidates[b], candidates)]
        ended += [b for b in active if b not in ended and used[b] >= budgets[b]]
        if progress:
            print(f"upper bound: {label}, round {rounds} (smoothing {smoothing:g} bit/s/Hz), {len(active)} starts, "
                  f"{used.max()} iterations, worst violation {violation.max():.2e}, best total reward "
                  f"{max(c.totals['total_reward'] for c in candidates):.4f}", file=sys.stderr)
        active = np.array([b for b in active if b not in ended], dtype=int)
    after = np.array([c.totals["total_reward"] for c in candidates])
    gained = np.flatnonzero(after - before >= SEARCH_GAIN * np.maximum(1.0, np.abs(after)))
    return gained, used, message


def _behind(candidate, candidates):
    """Whether a warm start's best is more than `RACE_MARGIN` of its episode's leader's below it."""
    leader = max(c.totals["total_reward"] for c in candidates if c.group == candidate.group)
    return candidate.totals["total_reward"] < leader - RACE_MARGIN * max(1.0, abs(leader))


def _search(model, candidates, max_iterations, progress):
    """Up to `SEARCHES` searches of every candidate (candidate b on the model's row b), each from
    its best so far with its powers half its own, half the budget spread evenly: silent slots
    (a budget spent early) pass no gradient to the jammers, and re-spreading revives them
    (measured in benchmarks/README.md, "Design choices, measured").  A candidate whose search
    gains less than `SEARCH_GAIN`, or falls behind its episode's leader, stops; each has
    `max_iterations` in all.  Returns (iterations used by the longest, how the last round
    stopped)."""
    problem = _Problem(model)
    even_w = np.clip(problem.p_total_mw / problem.n, problem.p_min_mw, problem.p_max_mw) * 1e-3
    used = np.zeros(len(candidates), dtype=int)
    searching = list(range(len(candidates)))
    message = "no iterations"
    for search in range(SEARCHES):
        searching = [b for b in searching if used[b] < max_iterations]
        if not searching:
            break
        chosen = [candidates[b] for b in searching]
        sub_model = model.take(searching)
        rows = _Problem(sub_model).pack(np.stack([c.positions_m for c in chosen]),
                                        0.5 * np.stack([c.powers_w for c in chosen]) + 0.5 * even_w)
        gained, spent, message = _anneal(sub_model, chosen, rows, max_iterations - used[searching], progress,
                                         f"search {search + 1}")
        for b, candidate in zip(searching, chosen):
            candidates[b] = candidate
        used[searching] += spent
        searching = [searching[i] for i in gained if not _behind(candidates[searching[i]], candidates)]
    return int(used.max(initial=0)), message


def _fingerprint(positions_m, powers_w):
    """An identity for one trajectory and its powers (their float64 bytes)."""
    digest = hashlib.sha256(np.ascontiguousarray(positions_m, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(powers_w, dtype=np.float64).tobytes())
    return digest.hexdigest()


KEY_RESOLUTION_M = 1e-6
"""Tracks are rounded to this (1 µm) in `episode_key`: one episode recorded by two versions of the
code can differ in the last bit (the vessel's height, 0 against 5.6e-17 m, on `extended`), which
must not make two bounds of one problem."""


def _tracks_digest(array_m):
    rounded = np.round(np.asarray(array_m, dtype=np.float64) / KEY_RESOLUTION_M) + 0.0  # + 0.0: no -0.0
    return hashlib.sha256(np.ascontiguousarray(rounded).tobytes()).hexdigest()


def episode_key(scenario, episode, max_iterations=DEFAULT_MAX_ITERATIONS):
    """The identity of an episode's bound: the scenario's content, the recorded Eve and MU
    tracks, the UAVs' start positions (each to `KEY_RESOLUTION_M`), the iteration limit and the
    solver's `CACHE_VERSION`; not the UAV trajectory the episode's policy flew, so every method's episode of one seed
    shares it (hex)."""
    return content_digest({"scenario": load_scenario(scenario).to_dict(), "eve_m": _tracks_digest(episode.eve_pos[1:]),
                           "mu_m": _tracks_digest(episode.mu_pos[1:]), "start_m": _tracks_digest(episode.uav_pos[0]),
                           "max_iterations": int(max_iterations), "version": CACHE_VERSION})


def planner_episodes(scenario, name, seed, count=1, policy_seed=None):
    """`count` recorded episodes of planner `name` on the scenario, seeded seed ... seed + count - 1."""
    from ..episodes import EpisodeRecorder
    from ..evaluation import evaluate
    from ..policies import make_policy

    policy, run_on = make_policy(name, scenario, policy_seed)
    recorder = EpisodeRecorder()
    evaluate(run_on, policy, episodes=count, seed=seed, progress=False, recorder=recorder)
    return recorder.episodes


def warm_starts(scenario, episode, others=()):
    """The trajectories a bound starts from, [(label, positions [N + 1, U, 3] m, powers [N, U] W)]:
    the episode's own (labelled by its policy), each of `others` (episodes of other methods on
    the same Eve and MU tracks), then the planners' episodes at the episode's seed - the
    heuristic's, greedy's, hover's and `RANDOM_STARTS` random policies' - none depending on
    which policy's episode was given.  Trajectories flown twice are kept once."""
    scenario = load_scenario(scenario)
    recorded = [(e.policy, e) for e in (episode, *others)]
    planned = [(name, planner_episodes(scenario, name, episode.seed, policy_seed=0)[0])
               for name in ("heuristic", "greedy", "hover")]
    planned += [(f"random {k + 1}", planner_episodes(scenario, "random", episode.seed, policy_seed=k)[0])
                for k in range(RANDOM_STARTS)]
    starts, seen = [], set()
    for label, e in recorded + planned:
        positions = np.array(e.uav_pos, dtype=np.float64)
        positions[0] = episode.uav_pos[0]  # every start leaves from the episode's own slot-0 positions
        powers = np.array(e.uav_power_w, dtype=np.float64)
        fingerprint = _fingerprint(positions, powers)
        if fingerprint not in seen:
            seen.add(fingerprint)
            starts.append((label, positions, powers))
    return starts


def _read_cache(cache, key):
    if cache is None or not (Path(cache) / f"{key}.json").is_file():
        return None
    return read_json(Path(cache) / f"{key}.json", "upper-bound cache entry", required=("bound", "tried"))


def _starts(scenario, episodes, entry):
    """The warm starts of one bound (`episodes` share its key): all of `warm_starts`, or, when the
    cache has the key (`entry`), the episodes' own trajectories it has not started from."""
    if entry is None:
        return warm_starts(scenario, episodes[0], episodes[1:])
    starts = [(e.policy, np.asarray(e.uav_pos, dtype=np.float64), np.asarray(e.uav_power_w, dtype=np.float64))
              for e in episodes]
    return [start for start in starts if _fingerprint(start[1], start[2]) not in set(entry["tried"])]


def _cached_candidate(entry, group):
    bound = entry["bound"]
    return _Candidate(bound["warm_start"], group, np.array(bound["positions_m"]), np.array(bound["powers_w"]),
                      {k: bound[k] for k in ("total_reward", "total_secrecy_rate", "total_energy_j")},
                      bound["max_constraint_violation"], bound["improved"])


def upper_bounds(scenario, episodes, max_iterations=DEFAULT_MAX_ITERATIONS, progress=False, cache=None):
    """`upper_bound` of each of `episodes` (of one scenario), all searched at once: episodes of
    one `episode_key` (several methods' episodes of one seed) share one bound, each of their own
    trajectories a warm start of it.  Batching the episodes shares torch's per-call cost, which
    dominates the solver's time at these sizes (benchmarks/README.md, "The offline upper
    bound").  Returns one `UpperBound` per episode, in their order; iterations and wall_s are
    the whole call's."""
    begun = time.perf_counter()
    scenario = load_scenario(scenario)
    models = [_model(scenario, e) for e in episodes]  # refuses an episode of another scenario
    keys = [episode_key(scenario, e, max_iterations) for e in episodes]
    groups = {key: [i for i, k in enumerate(keys) if k == key] for key in dict.fromkeys(keys)}
    entries = {key: _read_cache(cache, key) for key in groups}
    candidates, rows, started = [], [], {}
    for g, (key, members) in enumerate(groups.items()):
        starts = _starts(scenario, [episodes[i] for i in members], entries[key])
        started[key] = {_fingerprint(p, w) for _, p, w in starts}
        model = models[members[0]]
        for label, positions, powers in starts:
            totals = _totals(model, positions[None], powers[None])[0]
            violation = max(_violations(model, positions, powers).values())
            candidates.append(_Candidate(label, g, positions, powers, totals, violation))
            rows.append(model)
    iterations, message = _search(_stack(rows), candidates, max_iterations, progress) \
        if candidates and max_iterations > 0 else (0, "no iterations" if candidates else "from the cache")
    results = [None] * len(episodes)
    for g, (key, members) in enumerate(groups.items()):
        entry, mine = entries[key], [c for c in candidates if c.group == g]
        feasible = [c for c in mine if c.violation <= FEASIBILITY_TOLERANCE] + ([_cached_candidate(entry, g)]
                                                                                if entry else [])
        reached = {**(entry["bound"]["warm_starts"] if entry else {}),
                   **{c.label: c.totals["total_reward"] if c.violation <= FEASIBILITY_TOLERANCE else None
                      for c in mine}}
        best = max(feasible, key=lambda c: c.totals["total_reward"], default=None)
        if cache is not None and best is not None and (entry is None or started[key]):
            record = _result(models[members[0]], best, best.totals, reached, key, iterations, 0.0, message)
            tried = sorted(set(entry["tried"] if entry else ()) | started[key])
            write_json(Path(cache) / f"{key}.json", {"key": key, "tried": tried, "bound": record.to_dict()})
        for i in members:
            episode, model = episodes[i], models[i]
            own_positions = np.array(episode.uav_pos, dtype=np.float64)
            own_powers = np.array(episode.uav_power_w, dtype=np.float64)
            own = _totals(model, own_positions[None], own_powers[None])[0]
            chosen = best
            if chosen is None or chosen.totals["total_reward"] <= own["total_reward"]:
                # nothing feasible beats the episode's own trajectory: the bound is its own score
                chosen = _Candidate(episode.policy, g, own_positions, own_powers, own,
                                    max(_violations(model, own_positions, own_powers).values()))
            results[i] = _result(model, chosen, own, reached, key, iterations, time.perf_counter() - begun, message)
    return results


def _result(model, chosen, own, reached, key, iterations, wall_s, message):
    return UpperBound(**chosen.totals, start=own, gap=chosen.totals["total_reward"] - own["total_reward"],
                      positions_m=chosen.positions_m, powers_w=chosen.powers_w, agents=list(model.agents),
                      max_constraint_violation=chosen.violation, iterations=int(iterations), wall_s=wall_s,
                      improved=chosen.totals["total_reward"] > own["total_reward"], message=message,
                      warm_start=chosen.label, warm_starts=reached, key=key)


def upper_bound(scenario, episode, max_iterations=DEFAULT_MAX_ITERATIONS, progress=False, cache=None):
    """The best total reward of `episode` with hindsight: every UAV's trajectory and powers
    optimised over the whole episode under the deterministic model (fading and shadowing
    off, the recorded Eve and MU trajectories), subject to every hard constraint (see the
    module docstring): the best optimum over the warm starts of `warm_starts` (the episode's
    own, the heuristic's, greedy's, hover's and random ones), all searched at once, so that it
    does not depend on which policy's episode was given.

    `cache`: a folder where the bound of each `episode_key` is kept with the trajectories it
    has started from; a later call for the same key (another method's episode of the same
    seed) returns it, first searching from that episode's own trajectory if it is new there
    and keeping whichever is higher, so that every method of an episode is measured against
    one number.  `upper_bounds` bounds many episodes in one batch.

    Returns an `UpperBound`: the optimum's total reward (no unit), total secrecy rate
    (bit/s/Hz) and total energy (J); the episode's own (`deterministic_objective`); the gap
    between them (>= 0: when nothing feasible beats the episode's own, it is returned);
    positions (m) and powers (W); the largest constraint violation; the start the optimum came
    from and what each start reached; iterations and wall-clock seconds.  At most
    `max_iterations` L-BFGS-B iterations in all; `progress` prints one line per
    augmented-Lagrangian round to stderr."""
    return upper_bounds(scenario, [episode], max_iterations, progress, cache)[0]
