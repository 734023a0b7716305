"""What the networks read: the global state and each UAV's observation, with each Eve's
history either kept (the ablation 'without the LSTM') or replaced by the predictor's
estimate (paper Section V-C: the state shrinks from M x Z x 4 to M x 4 Eve entries)."""

import numpy as np

from ..layout import observation_layout, state_layout, uav_names


class NetworkInputs:
    """Turns the simulator's vectors into the networks' inputs, keyed 'state' and by agent."""

    def __init__(self, scenario, transform=None):
        self.scenario = scenario
        self.transform = transform
        self.agents = uav_names(scenario)
        self.eve_entries = scenario.n_eves * scenario.observation.history * 4
        if transform is None:
            self.names = {"state": state_layout(scenario).names}
            self.names.update((a, observation_layout(scenario, a).names) for a in self.agents)
        else:
            self.names = {"state": tuple(transform.state_names())}
            self.names.update((a, tuple(transform.observation_names(a))) for a in self.agents)
        self.dims = {key: len(names) for key, names in self.names.items()}

    def eve_history(self, obs_alice):
        """[B, M, Z, 4] every Eve's history, read from the tail of Alice's observations."""
        s = self.scenario
        tail = obs_alice[:, obs_alice.shape[1] - self.eve_entries:]
        return tail.reshape(len(obs_alice), s.n_eves, s.observation.history, 4)

    def batch(self, obs_alice, obs_bobs, state):
        """{'state': [B, Ds], agent: [B, D_agent]} float32 copies of a batch of the simulator's vectors.

        Copies: the simulator's vectors are its buffers, overwritten by its next step, and the
        trainer keeps these inputs past it (as the transition's start)."""
        if self.transform is not None:
            obs_alice, obs_bobs, state = self.transform.apply(obs_alice, obs_bobs, state, self.eve_history(obs_alice))
        out = {"state": np.array(state, dtype=np.float32), "alice": np.array(obs_alice, dtype=np.float32)}
        for j, agent in enumerate(self.agents[1:]):
            out[agent] = np.array(obs_bobs[:, j], dtype=np.float32)
        return out

    def agent(self, agent, observation):
        """One agent's input from its own observation only (decentralised execution)."""
        observation = np.asarray(observation, dtype=np.float32)
        if self.transform is not None:
            observation = self.transform.observation(agent, observation)
        return np.asarray(observation, dtype=np.float32)
