"""Policies that need no training, acting on a batch of copies, and the registry the CLI picks from.

A policy maps the batched simulator's observations to one action per UAV:
``act(obs_alice [B, D_alice], obs_bobs [B, J, D_jammer], state [B, D_state])``
returns ``[B, U, 4]`` float64 in [-1, 1], UAVs in the simulator's agent order
(``alice``, ``bob_0`` ...), each row ``[dx, dy, dz, p]`` (docs/MODEL.md, "Actions and hard constraints").

`POLICIES` maps a name to a factory ``(scenario, seed) -> (policy, scenario_to_run)``:
a policy may change the scenario it is run on (``nojam`` switches the jammers
off: docs/MODEL.md, "Actions and hard constraints").  Later policies (learned, greedy)
register themselves with `register_policy`.
"""

from collections.abc import Callable

import numpy as np

from .errors import InvalidInput
from .physics.uav import power_action
from .scenario import Scenario, load_scenario
from .sim.layout import observation_layout, uav_names

__all__ = ["POLICIES", "GreedyPolicy", "HeuristicPolicy", "HoverPolicy", "Policy", "RandomPolicy", "even_spread_power_action", "make_policy",
           "register_policy"]


class Policy:
    """Maps a batch of observations to a batch of actions ``[B, U, 4]`` in [-1, 1]."""

    name = "policy"
    """What results call this policy (`make_policy` sets it to the registry name)."""

    def act(self, obs_alice, obs_bobs, state):
        raise NotImplementedError

    def bind(self, simulator):
        """Called by `marjam.evaluation.evaluate` with the simulator it is about to step;
        a policy that plans on copies of the state (greedy) keeps it."""


class RandomPolicy(Policy):
    """Uniform actions in [-1, 1] from the policy's own generator.

    The generator is a child of ``SeedSequence(seed)``, so it never replays the
    stream of a simulator copy seeded with the same number.
    """

    name = "random"

    def __init__(self, n_uavs, seed=None):
        self.n_uavs = int(n_uavs)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])

    def act(self, obs_alice, obs_bobs, state):
        return self.rng.uniform(-1.0, 1.0, size=(len(obs_alice), self.n_uavs, 4))


def even_spread_power_action(scenario):
    """The power action ``p`` that spends each UAV's budget evenly over the slots.

    Solves ``P_min + (p + 1) / 2 (P_max - P_min) = P_total / N`` for p, clipped
    to [-1, 1]; ``-1`` when ``P_max == P_min`` (every p maps to the same power).
    """
    return power_action(scenario.constraints, scenario.constraints.p_total_mw / scenario.time.slots)


class HoverPolicy(Policy):
    """Every UAV stays where it is and transmits its budget spread evenly over the slots."""

    name = "hover"

    def __init__(self, scenario):
        scenario = load_scenario(scenario)
        self.n_uavs = len(uav_names(scenario))
        self.power_action = even_spread_power_action(scenario)

    def act(self, obs_alice, obs_bobs, state):
        actions = np.zeros((len(obs_alice), self.n_uavs, 4))
        actions[:, :, 3] = self.power_action
        return actions


class HeuristicPolicy(Policy):
    """A hand-written controller: Alice flies straight towards the MU (as far as her box allows) and
    spreads her budget evenly over the slots; jammer j flies towards the last place it saw Eve
    j mod M (holding still before the first sighting) and whispers at `jammer_power_mw`: close above
    its Eve that drowns the Eve, while hardly reaching the MU.  No learning, no planning; a floor
    every learned method must clear (`examples/quickstart.py` drives it in a PettingZoo loop)."""

    name = "heuristic"
    JAMMER_POWER_MW = 0.2
    """The jammers' power: low enough to stay under the interference limit at the MU (mW)."""

    def __init__(self, scenario, jammer_power_mw=JAMMER_POWER_MW):
        scenario = load_scenario(scenario)
        self.agents = uav_names(scenario)
        self.step_m = scenario.uav.max_speed_h_mps * scenario.time.slot_s  # the farthest a UAV flies in a slot
        self.alice_power = even_spread_power_action(scenario)
        self.jammer_power = power_action(scenario.constraints, jammer_power_mw)
        alice = observation_layout(scenario, "alice")
        self._alice_xy = [alice.index("self.x_m"), alice.index("self.y_m")]
        self._mu_xy = [alice.index("mu.x_m"), alice.index("mu.y_m")]
        self._bob_xy, self._eve_hist = [], []
        for j, agent in enumerate(self.agents[1:]):
            bob = observation_layout(scenario, agent)
            m = j % scenario.n_eves
            self._bob_xy.append([bob.index("self.x_m"), bob.index("self.y_m")])
            self._eve_hist.append([[bob.index(f"eve_{m}.hist[{k}].{field}") for field in ("x_m", "y_m", "mask")]
                                   for k in range(scenario.observation.history)])

    def _towards(self, here, target):
        """[B, 2] displacement actions from `here` to `target`, at most one slot's flight."""
        delta = (target - here) / self.step_m
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        return delta / np.maximum(norm, 1.0)

    def act(self, obs_alice, obs_bobs, state):
        actions = np.zeros((len(obs_alice), len(self.agents), 4))
        actions[:, 0, :2] = self._towards(obs_alice[:, self._alice_xy], obs_alice[:, self._mu_xy])
        actions[:, 0, 3] = self.alice_power
        for j, (xy, hist) in enumerate(zip(self._bob_xy, self._eve_hist)):
            obs = obs_bobs[:, j]
            here, target = obs[:, xy], obs[:, xy].copy()  # unseen so far: hold still
            for x, y, mask in hist:  # oldest first: the latest sighting wins
                seen = obs[:, mask] > 0.5
                target[seen] = obs[seen][:, [x, y]]
            actions[:, 1 + j, :2] = self._towards(here, target)
            actions[:, 1 + j, 3] = self.jammer_power
        return actions


PolicyFactory = Callable[[Scenario, int | None], tuple[Policy, Scenario]]
POLICIES: dict[str, PolicyFactory] = {}
"""Registry: name -> ``factory(scenario, seed) -> (policy, scenario_to_run)``."""


def register_policy(name):
    """Decorator adding a factory ``(scenario, seed) -> (policy, scenario_to_run)`` to `POLICIES`."""

    def decorate(factory):
        if name in POLICIES:
            raise ValueError(f"policy {name!r} is already registered")
        POLICIES[name] = factory
        return factory

    return decorate


MAX_CANDIDATES = 10_000
"""The most joint actions greedy tries a slot (``--candidates``): each is a clone of the copy,
stepped; the paper's greedy and the default take 64."""


class GreedyPolicy(Policy):
    """Each slot, the best immediate reward among `candidates` joint actions (the paper's greedy).

    For every copy, the candidates (uniform random joint actions, and the hover
    action) are stepped on clones of its current state in one batched call; the
    clones carry the episode's pre-drawn randomness, so each candidate's reward is
    exactly what the slot would give it, and the original is not disturbed.
    """

    name = "greedy"

    def __init__(self, scenario, candidates=64, seed=None):
        if int(candidates) < 1:
            raise ValueError(f"greedy needs at least one candidate, got {candidates}")
        if int(candidates) > MAX_CANDIDATES:
            raise InvalidInput(f"candidates: {int(candidates):,}: greedy steps at most {MAX_CANDIDATES:,} candidates "
                               "a slot (each a clone of the copy; the default is 64)")
        self.n_uavs = len(uav_names(scenario))
        self.candidates = int(candidates)
        self.hover = HoverPolicy(scenario)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        self.simulator = None
        self.last_candidate_rewards = None  # [B, K] of the last decision, for inspection

    @property
    def scratch_copies(self):
        """The simulator copies it clones each slot (its candidates), beside the evaluation's own:
        `marjam.evaluation.evaluation_bytes` counts them."""
        return self.candidates

    def bind(self, simulator):
        self.simulator = simulator

    def act(self, obs_alice, obs_bobs, state):
        if self.simulator is None:
            raise RuntimeError("the greedy policy plans on the simulator's state: bind(simulator) first "
                               "(marjam.evaluation.evaluate does)")
        batch = len(obs_alice)
        actions = np.empty((batch, self.n_uavs, 4))
        self.last_candidate_rewards = np.empty((batch, self.candidates))
        for b in range(batch):
            candidates = self.rng.uniform(-1.0, 1.0, (self.candidates, self.n_uavs, 4))
            candidates[0] = self.hover.act(obs_alice[b:b + 1], obs_bobs[b:b + 1], state[b:b + 1])[0]
            clones = self.simulator.clone(index=b, copies=self.candidates)
            clones.step(candidates)
            self.last_candidate_rewards[b] = clones.reward
            actions[b] = candidates[int(np.argmax(clones.reward))]
        return actions


@register_policy("greedy")
def _greedy(scenario, seed, candidates=64):
    return GreedyPolicy(scenario, candidates, seed), scenario


@register_policy("random")
def _random(scenario, seed):
    return RandomPolicy(len(uav_names(scenario)), seed), scenario


@register_policy("heuristic")
def _heuristic(scenario, seed):
    return HeuristicPolicy(scenario), scenario


@register_policy("hover")
def _hover(scenario, seed):
    return HoverPolicy(scenario), scenario


@register_policy("nojam")
def _nojam(scenario, seed):
    """The paper's non-jamming approach: the jammers are absent
    (docs/MODEL.md, "Actions and hard constraints"); Alice hovers."""
    scenario = scenario.changed(jamming=False)
    return HoverPolicy(scenario), scenario


def make_policy(name, scenario, seed=None, **options):
    """``(policy, scenario_to_run)`` for a registered policy name; the scenario may be a name or path.
    `options` go to the policy's factory (greedy: ``candidates``)."""
    if name not in POLICIES:
        raise KeyError(f"unknown policy {name!r}; policies: {', '.join(sorted(POLICIES))}")
    policy, scenario = POLICIES[name](load_scenario(scenario), seed, **options)
    policy.name = name
    return policy, scenario
