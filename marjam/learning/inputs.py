"""What the networks read: the global state and each UAV's observation, with each Eve's
history either kept (the baselines, and the ablation 'without the LSTM') or replaced by the
predictor's estimate (paper Section V-C: the state shrinks from M x Z x 4 to M x 4 Eve
entries), and optionally each UAV's fair share of its power budget.

The fair share, ``budget_share``, is the budget left per slot left, relative to P_max:
``budget_left / ((N - n) P_max)``, clipped to [0, 1].  1 means "full power in every remaining
slot stays within the budget"; it is the pacing signal of scenarios whose budget binds
(N P_max > P_total), where it is appended to each UAV's input and, per UAV, to the state.
The networks could in principle derive it from ``slot_frac`` and ``budget_frac``, but only
through a division they would have to learn.
"""

import numpy as np

from ..sim.layout import observation_layout, state_layout, uav_names


class NetworkInputs:
    """Turns the simulator's vectors into the networks' inputs, keyed 'state' and by agent."""

    def __init__(self, scenario, transform=None, budget_share=False):
        self.scenario = scenario
        self.transform = transform
        self.budget_share = bool(budget_share)
        self.agents = uav_names(scenario)
        self.eve_entries = scenario.n_eves * scenario.observation.history * 4
        if transform is None:
            self.names = {"state": state_layout(scenario).names}
            self.names.update((a, observation_layout(scenario, a).names) for a in self.agents)
        else:
            self.names = {"state": tuple(transform.state_names())}
            self.names.update((a, tuple(transform.observation_names(a))) for a in self.agents)
        if self.budget_share:
            self.names["state"] += tuple(f"{a}.budget_share" for a in self.agents)
            for a in self.agents:
                self.names[a] += ("self.budget_share",)
            layout = state_layout(scenario)
            self._state_budget = [layout.index(f"{a}.budget_frac") for a in self.agents]
            self._obs_budget = observation_layout(scenario, "alice").index("self.budget_frac")
        self.dims = {key: len(names) for key, names in self.names.items()}

    def fair_share(self, slot_frac, budget_frac):
        """Budget left per slot left over P_max, in [0, 1] (module docstring), elementwise."""
        s = self.scenario
        slots_left = np.maximum(s.time.slots * (1.0 - np.asarray(slot_frac, dtype=np.float64)), 1.0)
        per_slot = np.asarray(budget_frac, dtype=np.float64) * s.constraints.p_total_mw / slots_left
        if s.constraints.p_max_mw <= 0:
            return np.ones_like(per_slot)
        return np.clip(per_slot / s.constraints.p_max_mw, 0.0, 1.0)

    def eve_history(self, obs_alice):
        """[B, M, Z, 4] every Eve's history, read from the tail of Alice's observations."""
        s = self.scenario
        tail = obs_alice[:, obs_alice.shape[1] - self.eve_entries:]
        return tail.reshape(len(obs_alice), s.n_eves, s.observation.history, 4)

    def batch(self, obs_alice, obs_bobs, state):
        """{'state': [B, Ds], agent: [B, D_agent]} float32 copies of a batch of the simulator's vectors.

        Copies: the simulator's vectors are its buffers, overwritten by its next step, and the
        trainer keeps these inputs past it (as the transition's start)."""
        shares = None
        if self.budget_share:  # from the raw state, before a transform reshapes it: [B, U]
            shares = self.fair_share(state[:, :1], state[:, self._state_budget]).astype(np.float32)
        if self.transform is not None:
            obs_alice, obs_bobs, state = self.transform.apply(obs_alice, obs_bobs, state, self.eve_history(obs_alice))
        out = {"state": np.array(state, dtype=np.float32), "alice": np.array(obs_alice, dtype=np.float32)}
        for j, agent in enumerate(self.agents[1:]):
            out[agent] = np.array(obs_bobs[:, j], dtype=np.float32)
        if shares is not None:
            out["state"] = np.concatenate([out["state"], shares], axis=1)
            for u, agent in enumerate(self.agents):
                out[agent] = np.concatenate([out[agent], shares[:, u:u + 1]], axis=1)
        return out

    def agent(self, agent, observation):
        """One agent's input from its own observation only (decentralised execution)."""
        observation = np.asarray(observation, dtype=np.float32)
        share = None
        if self.budget_share:
            share = self.fair_share(observation[0], observation[self._obs_budget])
        if self.transform is not None:
            observation = self.transform.observation(agent, observation)
        observation = np.asarray(observation, dtype=np.float32)
        if share is not None:
            observation = np.append(observation, np.float32(share))
        return observation


def build_inputs(scenario, predictor, budget_share=False):
    if predictor is None:
        return NetworkInputs(scenario, budget_share=budget_share)
    from .predictor import (
        EveEstimateTransform,  # torch and the LSTM only when a predictor is used
    )

    return NetworkInputs(scenario, EveEstimateTransform(scenario, predictor), budget_share=budget_share)
