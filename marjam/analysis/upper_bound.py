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
`FEASIBILITY_TOLERANCE`, relative to its scale) and beats the start is
returned, else the start itself: the bound is never below its start.

scipy's SLSQP and trust-constr were tried first: SLSQP's dense subproblem
(800 variables on `approach`; its cost grows as the cube of the size, and
`extended` has 1600) was far slower and reached a lower reward, and
trust-constr did not reach feasibility (benchmarks/README.md, "Design choices, measured").

**Limits.**  The problem is non-convex (the secrecy rate, the max/min over
Eves, the penalty kinks), so the optimum is local: a bound on what the
recorded trajectory can be improved to, not a certified global optimum, and
different warm starts can end at slightly different optima (measured in
benchmarks/README.md, "Design choices, measured").  The
Eves' recorded trajectories are fixed: a policy's own moves can have pushed
an Eve (the security push-out), which the model does not redo; and the start
is scored under the deterministic model, not with the fading and shadowing
it was recorded under.  A start with a power below P_min (the simulator's
budget cap allows one in the slot that spends the budget) counts as
infeasible when P_min > 0.
"""

import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from scipy.optimize import fmin_l_bfgs_b

from ..physics.autograd import on_namespace
from ..physics.channels import free_space_gain, loss_db_to_gain, u2v_path_loss_db
from ..physics.energy import propulsion_power_w, slot_energy_j
from ..physics.slot import slot_outcome
from ..physics.uav import clip_to_box, norm_clip_scale, power_action_for
from ..scenario import load_scenario
from ..sim.kernel import Params, pack_parameters
from ..sim.layout import uav_names, world_bounds

__all__ = ["FEASIBILITY_TOLERANCE", "UpperBound", "actions_for", "constraint_violations", "deterministic_objective",
           "upper_bound"]

FEASIBILITY_TOLERANCE = 1e-6
"""Largest constraint violation, relative to the constraint's own scale, a solution may keep."""
DEFAULT_MAX_ITERATIONS = 5000
"""L-BFGS-B iterations, over all rounds, unless told otherwise."""
INNER_ITERATIONS = 200
"""L-BFGS-B iterations per augmented-Lagrangian round, at most."""
INITIAL_PENALTY = 1e3
"""rho of the first round (constraints are scaled to order 1); x10 while the violation shrinks slowly."""
STALL_GAIN = 1e-5
"""An exact round that raises the best feasible total reward by less than this fraction ends the search."""
SEARCHES = 10
"""Searches at most: the first from the recorded episode, each later one from the best so far."""
SEARCH_GAIN = 1e-3
"""A search that raises the best total reward by less than this fraction is the last."""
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
    """The fixed data of one deterministic episode: the scenario's numbers and the recording's
    starts, Eve and MU trajectories.  Shapes: N slots, U UAVs, M Eves."""

    params: Params  # the scenario's numbers, as the step kernel reads them
    agents: tuple
    box_m: np.ndarray  # [U, 2, 3] min, max
    start_m: np.ndarray  # [U, 3] positions at slot 0
    eve_m: np.ndarray  # [N, M, 3] Eve positions at slots 1 ... N
    mu_m: np.ndarray  # [N, 3] MU positions at slots 1 ... N

    @property
    def slots(self):
        return self.eve_m.shape[0]

    @property
    def n_uavs(self):
        return self.box_m.shape[0]

    @property
    def n_eves(self):
        return self.eve_m.shape[1]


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
    return _Model(params, agents, params.uav_box_m, np.array(episode.uav_pos[0], dtype=np.float64),
                  np.array(episode.eve_pos[1:], dtype=np.float64), np.array(episode.mu_pos[1:], dtype=np.float64))


def _safe_norm(squared):
    return torch.sqrt(squared + _TINY_M2)


def _slot_terms(model, positions_m, powers_w, smoothing=0.0):
    """Per-slot terms of the deterministic episode, in torch (differentiable).

    positions_m [N + 1, U, 3] (row 0: the start), powers_w [N, U].  Returns a dict of
    tensors: ``reward`` [N], ``secrecy`` [N] (C_s, bit/s/Hz), ``energy_j`` [N, U],
    ``rate_mu`` [N] and ``rate_eve`` [N, M], each as the kernel's step computes it with
    fading and shadowing off.  A `smoothing` temperature > 0
    (bit/s/Hz) replaces C_s = max(0, min_m (R_M - R_Em)) by tau softplus(softmin_tau / tau),
    an upper approximation within about tau (log M + log 2) that passes a gradient
    everywhere; 0 gives the exact reward.
    """
    params = model.params
    slot_s = params.slot_s
    # 3. displacement flown and the energy of the slot (docs/MODEL.md, "UAV energy")
    step = positions_m[1:] - positions_m[:-1]  # [N, U, 3]
    horizontal2 = step[..., 0] ** 2 + step[..., 1] ** 2
    v_h = _safe_norm(horizontal2) / slot_s
    v_f = _safe_norm(horizontal2 + step[..., 2] ** 2) / slot_s
    v_f_previous = torch.cat([torch.zeros_like(v_f[:1]), v_f[:-1]])
    p_fly = _propulsion_power_w(v_h, params.blade_profile_w, params.induced_w, params.tip_speed_mps,
                                params.induced_velocity_mps, params.fuselage_drag_ratio, params.air_density_kgpm3,
                                params.rotor_solidity, params.rotor_area_m2)
    energy_j = _slot_energy_j(p_fly, slot_s, params.uav_mass_kg, v_f, v_f_previous, step[..., 2])
    # 6. link gains: U2V (mean fading gain 1, no shadowing) and U2U; then the slot's outcome, as the kernel's
    uav = positions_m[1:]
    mu = torch.as_tensor(model.mu_m, dtype=uav.dtype)
    eve = torch.as_tensor(model.eve_m, dtype=uav.dtype)
    d_mu = _safe_norm(((uav - mu[:, None, :]) ** 2).sum(-1))  # [N, U]
    u2v_gain = _loss_db_to_gain(_u2v_path_loss_db(d_mu, params.ref_distance_m, params.exponent_index,
                                                  params.offset_db, 0.0))
    d_eve = _safe_norm(((uav[:, :, None, :] - eve[:, None, :, :]) ** 2).sum(-1))  # [N, U, M]
    u2u_gain = _free_space_gain(d_eve, params.carrier_hz)
    # The Eves ride along the batch axes: entry [n, m] of the outcome is slot n against Eve m alone
    # (slot_outcome's own loop over the Eves runs once), so the smoothed rounds see every Eve's
    # R_M - R_Em and autograd sums each link's gradient over the Eves in one reduction.
    rate_eve = torch.empty((model.slots, model.n_eves, 1), dtype=uav.dtype)
    outcome = _slot_outcome(..., powers_w[:, None, :], u2v_gain[:, None, :], u2u_gain.transpose(1, 2)[..., None],
                            energy_j.sum(-1)[:, None], params, rate_eve, torch.empty_like(rate_eve))
    # 7. penalties and reward (docs/MODEL.md, "Reward and penalties"), the secrecy over the Eves
    # smoothed or exact
    if smoothing > 0:
        worst = -smoothing * torch.logsumexp(-outcome.secrecy_unclipped / smoothing, -1)
        secrecy = smoothing * torch.nn.functional.softplus(worst / smoothing)
    else:
        secrecy = outcome.secrecy.amin(-1)  # C_s = min_m [R_M - R_Em]^+
    reward = (params.w_secrecy * params.mu_secrecy * secrecy + outcome.energy_term.reshape(-1)
              + outcome.rate_term.reshape(-1) + torch.as_tensor(outcome.interference_term).reshape(-1))
    return {"reward": reward, "secrecy": secrecy, "energy_j": energy_j, "rate_mu": outcome.rate_mu[:, 0],
            "rate_eve": rate_eve[..., 0]}


def _totals(model, positions_m, powers_w):
    with torch.no_grad():
        terms = _slot_terms(model, torch.as_tensor(positions_m, dtype=torch.float64),
                            torch.as_tensor(powers_w, dtype=torch.float64))
    return {"total_reward": float(terms["reward"].sum()), "total_secrecy_rate": float(terms["secrecy"].sum()),
            "total_energy_j": float(terms["energy_j"].sum())}


def deterministic_objective(scenario, episode):
    """The recorded trajectory and powers of `episode` under the deterministic model (fading and
    shadowing off, the recorded Eve and MU trajectories).

    Returns ``total_reward`` (sum over the N slots of the reward of
    docs/MODEL.md, "Reward and penalties", no unit),
    ``total_secrecy_rate`` (sum_n C_s, bit/s/Hz) and ``total_energy_j`` (propulsion energy of
    every UAV taking part, J).  For an episode recorded with fading off, shadowing 0 and
    static Eves this is the simulator's own total reward."""
    model = _model(scenario, episode)
    return _totals(model, episode.uav_pos, episode.uav_power_w)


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


def _violations(model, positions_m, powers_w):
    params = model.params
    pos, power = np.asarray(positions_m, dtype=np.float64), np.asarray(powers_w, dtype=np.float64)
    lo, hi = model.box_m[:, 0], model.box_m[:, 1]
    size = np.maximum(hi - lo, 1.0)
    reach_h = params.max_speed_h_mps * params.slot_s
    reach_v = params.max_speed_v_mps * params.slot_s
    step = np.diff(pos, axis=0)
    p_min, p_max, p_total = params.p_min_w, params.p_max_w, params.p_total_w
    d_min = params.eve_min_distance_m
    d_eve = np.linalg.norm(pos[1:, 0, None, :] - model.eve_m, axis=-1)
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
    """The optimum of one deterministic episode, and the warm start it came from."""

    total_reward: float
    """Total reward of the optimum over the N slots (docs/MODEL.md, "Reward and penalties"; no unit)."""
    total_secrecy_rate: float
    """sum_n C_s of the optimum, bit/s/Hz."""
    total_energy_j: float
    """Propulsion energy of every UAV at the optimum, J."""
    start: dict
    """`deterministic_objective` of the warm start (the recorded episode)."""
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
    """L-BFGS-B iterations run, over all searches and rounds."""
    wall_s: float
    """Wall-clock time of the optimisation, s."""
    improved: bool
    """Whether a feasible point better than the start was found (False: the start is returned)."""
    message: str
    """The optimiser's own account of how it stopped."""

    def to_dict(self):
        """Every field as JSON-serialisable Python values (arrays as nested lists), units in the key names."""
        out = asdict(self)
        out["positions_m"] = self.positions_m.tolist()
        out["powers_w"] = self.powers_w.tolist()
        return out


class _Problem:
    """The deterministic episode as the optimiser sees it: x = [positions of slots 1 ... N, m
    (N U 3 entries); power variables y (N U, see `_fraction`)], objective the negated total
    reward, box and power range as bounds, the other constraints as c(x) >= 0, each scaled
    to order 1."""

    def __init__(self, model):
        params = model.params
        self.model = model
        self.n, self.u = model.slots, model.n_uavs
        self.n_pos = self.n * self.u * 3
        self.reach_h_m = params.max_speed_h_mps * params.slot_s
        self.reach_v_m = params.max_speed_v_mps * params.slot_s
        self.p_min_mw, self.p_max_mw, self.p_total_mw = params.p_min_w * 1e3, params.p_max_w * 1e3, params.p_total_w * 1e3
        self.d_min_m = params.eve_min_distance_m
        self.start = torch.as_tensor(model.start_m, dtype=torch.float64)
        self.eve = torch.as_tensor(model.eve_m, dtype=torch.float64)
        self.evaluations = 0

    # Powers travel as y in [log eps, 0], P = P_min + (P_max - P_min) (e^y - eps) / (1 - eps): the
    # rates are logarithmic in power, and a jammer's best power can be 1e-6 of P_max, so a
    # linear power variable would be far stiffer than the positions (measured: L-BFGS-B then
    # left the jammers where they started).  P = P_min exactly at the lower bound.
    def _fraction(self, y):
        """(P - P_min) / (P_max - P_min) of a power variable y in [log eps, 0]."""
        return (np.exp(y) - POWER_EPS) / (1.0 - POWER_EPS)

    def pack(self, positions_m, powers_w):
        span = max(self.p_max_mw - self.p_min_mw, 1e-300)
        fraction = np.clip((np.asarray(powers_w, dtype=np.float64) * 1e3 - self.p_min_mw) / span, 0.0, 1.0)
        y = np.log(POWER_EPS + fraction * (1.0 - POWER_EPS))
        return np.concatenate([np.asarray(positions_m, dtype=np.float64)[1:].ravel(), y.ravel()])

    def unpack(self, x):
        """(positions [N + 1, U, 3] m, powers [N, U] W) of a variable vector."""
        positions = np.concatenate([self.model.start_m[None], x[:self.n_pos].reshape(self.n, self.u, 3)])
        y = x[self.n_pos:].reshape(self.n, self.u)
        powers_mw = self.p_min_mw + (self.p_max_mw - self.p_min_mw) * self._fraction(y)
        return positions, np.clip(powers_mw, self.p_min_mw, self.p_max_mw) * 1e-3

    def bounds(self):
        lo = np.broadcast_to(self.model.box_m[:, 0], (self.n, self.u, 3)).ravel()
        hi = np.broadcast_to(self.model.box_m[:, 1], (self.n, self.u, 3)).ravel()
        n_power = self.n * self.u
        return (np.concatenate([lo, np.full(n_power, np.log(POWER_EPS))]), np.concatenate([hi, np.zeros(n_power)]))

    def _split(self, xt):
        positions = torch.cat([self.start[None], xt[:self.n_pos].reshape(self.n, self.u, 3)])
        fraction = (torch.exp(xt[self.n_pos:].reshape(self.n, self.u)) - POWER_EPS) / (1.0 - POWER_EPS)
        return positions, self.p_min_mw + (self.p_max_mw - self.p_min_mw) * fraction

    def constraints(self, positions_m, powers_mw):
        """c >= 0: horizontal and vertical reach per slot and UAV, budget per UAV, Eve distance."""
        step = positions_m[1:] - positions_m[:-1]
        parts = [1.0 - (step[..., 0] ** 2 + step[..., 1] ** 2).reshape(-1) / max(self.reach_h_m, 1e-9) ** 2,
                 1.0 - step[..., 2].reshape(-1) / max(self.reach_v_m, 1e-9),
                 1.0 + step[..., 2].reshape(-1) / max(self.reach_v_m, 1e-9),
                 1.0 - powers_mw.sum(0) / max(self.p_total_mw, 1e-9)]
        if self.d_min_m > 0:
            distance2 = ((positions_m[1:, 0, None, :] - self.eve) ** 2).sum(-1)
            parts.append(distance2.reshape(-1) / self.d_min_m ** 2 - 1.0)
        return torch.cat(parts)

    def lagrangian(self, x, multipliers, penalty, smoothing):
        """The augmented Lagrangian (Powell-Hestenes-Rockafellar, inequalities) and its gradient:
        -total reward + sum_i psi(c_i), psi = -lambda c + rho/2 c^2 while c < lambda / rho,
        else -lambda^2 / (2 rho)."""
        self.evaluations += 1
        xt = torch.tensor(x, dtype=torch.float64, requires_grad=True)
        positions, powers_mw = self._split(xt)
        loss = -_slot_terms(self.model, positions, powers_mw * 1e-3, smoothing)["reward"].sum()
        c = self.constraints(positions, powers_mw)
        active = c < multipliers / penalty
        loss = loss + torch.where(active, -multipliers * c + 0.5 * penalty * c * c,
                                  -multipliers ** 2 / (2.0 * penalty)).sum()
        (gradient,) = torch.autograd.grad(loss, xt)
        return float(loss.detach()), gradient.numpy()

    def constraint_values(self, x):
        with torch.no_grad():
            return self.constraints(*self._split(torch.as_tensor(x, dtype=torch.float64))).numpy()

    def repair(self, x):
        """A point of x's neighbourhood that keeps the box, reach and budget exactly: the UAVs
        fly the dynamics of docs/MODEL.md, "Actions and hard constraints", towards x's positions
        (steps clipped to the reach, then to the box, as the simulator does), powers clipped to their range and scaled into the budget.
        Returns (positions [N + 1, U, 3] m, powers [N, U] W)."""
        target, powers = self.unpack(x)
        lo, hi = self.model.box_m[:, 0], self.model.box_m[:, 1]
        flown = target.copy()
        for n in range(1, len(flown)):
            step = target[n] - flown[n - 1]
            step[:, :2] *= norm_clip_scale(np.hypot(step[:, 0], step[:, 1]), self.reach_h_m, 1.0)[:, None]
            step[:, 2] = np.clip(step[:, 2], -self.reach_v_m, self.reach_v_m)
            flown[n] = clip_to_box(flown[n - 1] + step, lo, hi)
        powers = np.clip(powers, self.p_min_mw * 1e-3, self.p_max_mw * 1e-3)
        spent = powers.sum(axis=0)
        budget = self.p_total_mw * 1e-3
        over = spent > budget
        powers[:, over] *= budget / spent[over]
        return flown, powers


def _anneal(problem, x, best, max_iterations, progress, label):
    """One augmented-Lagrangian search from x: the smoothed rounds, then exact rounds until they
    stall or the iterations run out.  `best` is the (positions, powers, totals, violation) to
    beat; returns (best, whether this search beat it, iterations used, how it stopped)."""
    model = problem.model
    lo, hi = problem.bounds()
    bounds = list(zip(lo, hi))
    x = np.clip(x, lo, hi)
    multipliers = np.zeros_like(problem.constraint_values(x))
    penalty, previous_violation = INITIAL_PENALTY, np.inf
    iterations, rounds, improved, message = 0, 0, False, "iteration limit reached"
    while iterations < max_iterations:
        smoothing = SMOOTHING_SCHEDULE[rounds] if rounds < len(SMOOTHING_SCHEDULE) else 0.0
        rounds += 1
        x, _, info = fmin_l_bfgs_b(problem.lagrangian, x, args=(torch.as_tensor(multipliers), penalty, smoothing),
                                   bounds=bounds, m=20, factr=10.0, pgtol=1e-9,
                                   maxiter=min(INNER_ITERATIONS, max_iterations - iterations))
        iterations += info["nit"]
        c = problem.constraint_values(x)
        violation = max(0.0, -float(c.min()))
        multipliers = np.maximum(0.0, multipliers - penalty * c)
        positions, powers = problem.repair(x)
        totals = _totals(model, positions, powers)
        repaired_violation = max(_violations(model, positions, powers).values())
        feasible = repaired_violation <= FEASIBILITY_TOLERANCE
        gain = totals["total_reward"] - best[2]["total_reward"]
        if feasible and gain > 0:
            best, improved = (positions, powers, totals, repaired_violation), True
        stalled = feasible and gain < STALL_GAIN * max(1.0, abs(best[2]["total_reward"]))
        if progress:
            print(f"upper bound: {label}, round {rounds} (smoothing {smoothing:g} bit/s/Hz, penalty {penalty:g}), "
                  f"{iterations} iterations, violation {violation:.2e}, total reward {totals['total_reward']:.4f} "
                  f"(best {best[2]['total_reward']:.4f})", file=sys.stderr)
        if smoothing == 0.0 and (info["nit"] == 0 or stalled or (info["warnflag"] == 0
                                                                 and violation <= FEASIBILITY_TOLERANCE)):
            message = "converged" if info["warnflag"] == 0 else f"stalled (last round: {info['task']})"
            break
        if violation > FEASIBILITY_TOLERANCE and violation > 0.25 * previous_violation:
            penalty *= 10.0
        previous_violation = violation
    return best, improved, iterations, message


def upper_bound(scenario, episode, max_iterations=DEFAULT_MAX_ITERATIONS, progress=False):
    """The best total reward of `episode` with hindsight: every UAV's trajectory and powers
    optimised over the whole episode under the deterministic model (fading and shadowing
    off, the recorded Eve and MU trajectories), subject to every hard constraint (see the
    module docstring), warm-started from the recorded trajectory and powers.

    Returns an `UpperBound`: the optimum's total reward (no unit), total secrecy rate
    (bit/s/Hz) and total energy (J); the start's (`deterministic_objective`); the gap
    between them (>= 0: when nothing feasible beats the start, the start is returned);
    positions (m) and powers (W); the largest constraint violation; iterations and
    wall-clock seconds.  At most `max_iterations` L-BFGS-B iterations in all; `progress`
    prints one line per augmented-Lagrangian round to stderr."""
    begun = time.perf_counter()
    model = _model(scenario, episode)
    problem = _Problem(model)
    start_positions = np.array(episode.uav_pos, dtype=np.float64)
    start_powers = np.array(episode.uav_power_w, dtype=np.float64)
    start = _totals(model, start_positions, start_powers)
    best = (start_positions, start_powers, start, max(_violations(model, start_positions, start_powers).values()))
    even_w = np.clip(problem.p_total_mw / problem.n, problem.p_min_mw, problem.p_max_mw) * 1e-3
    improved, iterations, message = False, 0, "no iterations"
    for search in range(SEARCHES):
        if iterations >= max_iterations:
            break
        # Each search starts from the best trajectory so far (the recorded one first), its powers
        # half its own, half the budget spread evenly: silent slots (a budget spent early) pass
        # no gradient to the jammers, and re-spreading revives them (measured in
        # benchmarks/README.md, "Design choices, measured").
        x = problem.pack(best[0], 0.5 * best[1] + 0.5 * even_w)
        before = best[2]["total_reward"]
        best, found, used, message = _anneal(problem, x, best, max_iterations - iterations, progress,
                                             f"search {search + 1}")
        improved |= found
        iterations += used
        if best[2]["total_reward"] - before < SEARCH_GAIN * max(1.0, abs(best[2]["total_reward"])):
            break
    positions, powers, optimum, violation = best
    return UpperBound(
        total_reward=optimum["total_reward"], total_secrecy_rate=optimum["total_secrecy_rate"],
        total_energy_j=optimum["total_energy_j"], start=start,
        gap=optimum["total_reward"] - start["total_reward"], positions_m=positions, powers_w=powers,
        agents=list(model.agents), max_constraint_violation=violation, iterations=int(iterations),
        wall_s=time.perf_counter() - begun, improved=improved, message=message)
