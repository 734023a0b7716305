"""marjam as a batched TorchRL environment: a thin layer over `BatchedSimulator`, B copies in one tensordict."""

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ..scenario import load_scenario
from ..sim.simulator import BatchedSimulator

ALICE_GROUP = "alice"
JAMMER_GROUP = "jammers"


class MarjamTorchEnv(EnvBase):
    """B copies of a scenario as one TorchRL environment (``batch_size=[B]``), its agents in two groups.

    **Groups.**  TorchRL stacks the agents of a group into one tensor, so a group's agents must
    share their observation and action shapes; Alice's observation is one entry shorter than a
    jammer's (her MU-rate feedback against their interference excess and Alice's power,
    `marjam.sim.layout`), and she plays another role.  The agents are therefore grouped by role,
    as TorchRL's VmasEnv and PettingZooEnv group agents by name: ``"alice"`` (``alice``, 1 agent)
    and ``"jammers"`` (``bob_0`` ... ``bob_{J-1}``); `group_map` says which.  Without jamming (J = 0)
    there is no ``"jammers"`` group.  (Zero-padding Alice's observation into one group of all
    UAVs would also work, but would hand her a constant entry and share a network across roles.)

    **Keys**, per copy (shapes after the batch dimension B; n is the group's size, 1 or J):

    =============================== ============ ==================================================
    key                             shape        what
    =============================== ============ ==================================================
    ``(group, "observation")``      [n, D_group] float32, `marjam.sim.layout.observation_layout`
    ``"state"``                     [D_state]    float32, the global state for centralised critics
    ``(group, "action")``           [n, 4]       ``[dx, dy, dz, p]`` in [-1, 1], clipped (docs/MODEL.md,
                                                 "Actions and hard constraints")
    ``(group, "reward")``           [n, 1]       float32, the team reward, the same for every agent
    ``done``, ``terminated``,       [1]          bool; per group too, ``(group, "done")`` [n, 1] ...
    ``truncated``
    =============================== ============ ==================================================

    Episodes end by truncation after N slots, for every agent at once: ``truncated`` and ``done``
    are True, ``terminated`` never is.  After the last slot ``("next", ...)`` holds that slot's
    observations; the copy starts a new episode at TorchRL's next (partial) reset, the ``_reset``
    masks that `step_and_maybe_reset`, collectors and ``rollout(break_when_any_done=False)`` pass:
    each copy masked restarts from its own generator, as the simulator's own auto-reset would,
    so copy i plays, episode after episode, exactly what ``BatchedSimulator(scenario, B, seed)``
    plays (and a single environment reset with seed ``seed + i``).

    **Seeding.**  Copy i is seeded ``seed + i`` (`BatchedSimulator`); `seed` None is the scenario
    file's seed.  ``set_seed(s)`` reseeds every copy (``s + i``) from the next full reset on.

    **Device.**  The simulator steps on the CPU (NumPy); its outputs are copied to `device`
    (``"cpu"`` or ``"cuda"``) and actions read back from it.  `parallel` is the simulator's:
    numba's threads over the copies (None: from `PARALLEL_FROM_BATCH` copies on).  A learner
    beside the environment wants False, as marjam's own trainer does: numba's threads spin
    between steps, and on a small machine they slowed torch's updates here tenfold.
    """

    def __init__(self, scenario, num_envs=1, seed=None, device="cpu", parallel=None):
        self.scenario = load_scenario(scenario)
        self.simulator = BatchedSimulator(self.scenario, num_envs, seed=seed, autoreset=False, parallel=parallel)
        """The underlying simulator (read it; stepping it skips this view)."""
        sim = self.simulator
        super().__init__(device=device, batch_size=torch.Size([sim.num_envs]))
        self.agent_names = list(sim.agents)
        self.group_map = {ALICE_GROUP: ["alice"]}
        if len(self.agent_names) > 1:
            self.group_map[JAMMER_GROUP] = self.agent_names[1:]
        self._make_specs()

    @property
    def num_envs(self):
        return self.simulator.num_envs

    def _make_specs(self):
        sim, B, device = self.simulator, self.batch_size, self.device
        observations, actions, rewards = {}, {}, {}
        done = {key: Categorical(2, (*B, 1), dtype=torch.bool, device=device)
                for key in ("done", "terminated", "truncated")}
        for group, agents in self.group_map.items():
            n = len(agents)
            layout = sim.observation_layouts[agents[0]]
            shape = (*B, n, len(layout))
            observations[group] = Composite(
                observation=Bounded(_expand(layout.low, shape), _expand(layout.high, shape), shape,
                                    dtype=torch.float32, device=device), shape=(*B, n))
            actions[group] = Composite(action=Bounded(-1.0, 1.0, (*B, n, 4), dtype=torch.float32, device=device),
                                       shape=(*B, n))
            rewards[group] = Composite(reward=Unbounded((*B, n, 1), dtype=torch.float32, device=device),
                                       shape=(*B, n))
            done[group] = Composite({key: Categorical(2, (*B, n, 1), dtype=torch.bool, device=device)
                                     for key in ("done", "terminated", "truncated")}, shape=(*B, n))
        state = sim.state_layout
        shape = (*B, len(state))
        observations["state"] = Bounded(_expand(state.low, shape), _expand(state.high, shape), shape,
                                        dtype=torch.float32, device=device)
        self.observation_spec = Composite(observations, shape=B, device=device)
        self.action_spec = Composite(actions, shape=B, device=device)
        self.reward_spec = Composite(rewards, shape=B, device=device)
        self.done_spec = Composite(done, shape=B, device=device)

    # --- TorchRL's hooks ------------------------------------------------------
    def _set_seed(self, seed):
        if seed is not None:  # None: keep the copies' generators as they are
            self.simulator.seed(int(seed))

    def _reset(self, tensordict=None, **kwargs):
        mask = self._reset_mask(tensordict)
        if mask is None or mask.all() or self.simulator._needs_reset:
            self.simulator.reset()
        else:
            self.simulator.reset_envs(mask)
        return self._output(reward=None, truncated=None)

    def _step(self, tensordict):
        sim = self.simulator
        actions = [tensordict.get((group, "action")) for group in self.group_map]
        joint = torch.cat(actions, dim=1).detach().to("cpu", torch.float64).numpy()
        sim.step(joint)  # [B, U, 4], UAVs in agent order: alice, then the jammers
        return self._output(reward=sim.reward, truncated=sim.slot >= sim.slots)

    def _reset_mask(self, tensordict):
        """[B] bool: the copies the ``_reset`` entries ask to restart (any agent's asks for its
        copy: every agent of a copy ends together); None when no entry is given."""
        if tensordict is None:
            return None
        masks = [tensordict.get(key) for key in self.reset_keys if key in tensordict.keys(True)]
        if not masks:
            return None
        mask = np.zeros(self.num_envs, dtype=bool)
        for m in masks:
            mask |= m.reshape(self.num_envs, -1).any(dim=1).cpu().numpy()
        return mask

    def _output(self, reward, truncated):
        """The tensordict of the copies' current slot: observations, state, and after a step the
        team reward per agent and the ends of the episodes."""
        sim, B, device = self.simulator, self.num_envs, self.device
        ended = torch.zeros(B, 1, dtype=torch.bool) if truncated is None else torch.as_tensor(truncated).reshape(B, 1)
        out = {"state": torch.tensor(sim.state), "done": ended.clone(), "truncated": ended.clone(),
               "terminated": torch.zeros(B, 1, dtype=torch.bool)}
        per_group = {ALICE_GROUP: sim.obs_alice[:, None, :], JAMMER_GROUP: sim.obs_bobs}
        for group, agents in self.group_map.items():
            n = len(agents)
            entry = {"observation": torch.tensor(per_group[group]),
                     "done": ended[:, None].expand(B, n, 1).clone(),
                     "truncated": ended[:, None].expand(B, n, 1).clone(),
                     "terminated": torch.zeros(B, n, 1, dtype=torch.bool)}
            if reward is not None:
                entry["reward"] = torch.tensor(reward, dtype=torch.float32).reshape(B, 1, 1).expand(B, n, 1).clone()
            out[group] = TensorDict(entry, batch_size=(B, n))
        return TensorDict(out, batch_size=(B,)).to(device)

    def __repr__(self):
        groups = ", ".join(f"{g}: {len(a)}" for g, a in self.group_map.items())
        return (f"{type(self).__name__}(scenario={self.scenario.name!r}, num_envs={self.num_envs}, "
                f"groups={{{groups}}}, device={self.device})")


def _expand(bound, shape):
    return torch.as_tensor(np.asarray(bound, dtype=np.float32)).expand(shape).clone()
