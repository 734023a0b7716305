"""The Eve estimate as a transform of the simulator's vectors: `EveEstimateTransform` replaces
each Eve's ``Z x 4`` history in the observations and the state by the predictor's estimate
``(x, y, z, seen)`` (paper Eq. (Simplified state)).  The networks read its output
(`marjam.learning.inputs`), `marjam.evaluation.evaluate` records its `estimates` as each Eve's
(`marjam.episodes.EpisodeRecorder`), and `EveEstimateWrapper` applies it to the PettingZoo
environment.
"""

import numpy as np

from ...scenario import load_scenario
from ...sim.layout import (
    Layout,
    eve_names,
    observation_layout,
    state_layout,
    uav_names,
    world_bounds,
)


class EveEstimateTransform:
    """Replaces each Eve's history (the trailing ``M x Z x 4`` entries of every
    observation and of the state) by its estimate ``(x, y, z, seen)``: ``M x 4``
    entries named ``eve_m.est.{x,y,z}_m``, ``eve_m.seen`` (paper Eq. (Simplified
    state)).  The rest of each vector is unchanged.  Works on batched arrays
    (one `EvePredictor.estimate` call for a batch, shared by all vectors of a
    copy, since every UAV sees the same histories) and on one agent's vector
    (decentralised execution: a UAV reads the histories from its own
    observation).  Outputs are float32; the histories are read as float32, as
    they appear in the observations, so both forms agree."""

    def __init__(self, scenario, predictor):
        self.scenario = s = load_scenario(scenario)
        self.predictor = predictor
        self.n_eves, self.history = s.n_eves, s.observation.history
        low, high = world_bounds(s)
        config = predictor.config()
        if (config["history"], config["n_eves"]) != (self.history, self.n_eves) or not (
                np.allclose(config["world_low_m"], low) and np.allclose(config["world_high_m"], high)):
            raise ValueError(f"the predictor (history {config['history']}, {config['n_eves']} Eves, world "
                             f"{config['world_low_m']} .. {config['world_high_m']}) was not built for scenario "
                             f"{s.name!r} (history {self.history}, {self.n_eves} Eves, world {low.tolist()} .. "
                             f"{high.tolist()})")
        self._raw_block = self.n_eves * self.history * 4
        self.raw_observation_layouts = {a: observation_layout(s, a) for a in uav_names(s)}
        self.raw_state_layout = state_layout(s)
        self.observation_layouts = {a: self._shrink(lay, low, high)
                                    for a, lay in self.raw_observation_layouts.items()}
        self.state_layout = self._shrink(self.raw_state_layout, low, high)

    def _shrink(self, layout, low, high):
        keep = len(layout) - self._raw_block
        names, lo, hi = list(layout.names[:keep]), list(layout.low[:keep]), list(layout.high[:keep])
        for eve in eve_names(self.scenario):
            for k, axis in enumerate("xyz"):
                names.append(f"{eve}.est.{axis}_m")
                lo.append(low[k])
                hi.append(high[k])
            names.append(f"{eve}.seen")
            lo.append(0.0)
            hi.append(1.0)
        return Layout(tuple(names), np.array(lo, dtype=np.float32), np.array(hi, dtype=np.float32))

    # --- layouts ------------------------------------------------------------------
    def observation_names(self, agent):
        return self.observation_layouts[agent].names

    def state_names(self):
        return self.state_layout.names

    def observation_space(self, agent):
        from gymnasium import spaces
        layout = self.observation_layouts[agent]
        return spaces.Box(layout.low, layout.high, dtype=np.float32)

    def state_space(self):
        from gymnasium import spaces
        return spaces.Box(self.state_layout.low, self.state_layout.high, dtype=np.float32)

    # --- the transform --------------------------------------------------------------
    def _histories(self, vectors):
        """The Eve histories [B, M, Z, 4] read back from the tail of vectors [B, D]."""
        return vectors[:, -self._raw_block:].reshape(-1, self.n_eves, self.history, 4)

    def estimates(self, eve_hist):
        """eve_hist [B, M, Z, 4] -> the estimate block [B, M * 4], float32."""
        hist = np.asarray(eve_hist).astype(np.float32)  # as the observations carry them
        estimate = self.predictor.estimate(hist, eve=np.arange(self.n_eves)[None, :])
        return estimate.astype(np.float32).reshape(hist.shape[0], self.n_eves * 4)

    def _replace(self, vectors, block):
        vectors = np.asarray(vectors, dtype=np.float32)
        return np.concatenate([vectors[..., :-self._raw_block], block], axis=-1)

    def _block_for(self, obs_alice, eve_hist):
        return self.estimates(self._histories(np.asarray(obs_alice, dtype=np.float32)) if eve_hist is None
                              else eve_hist)

    def _with_block(self, obs_alice, obs_bobs, block):
        obs_bobs = np.asarray(obs_bobs, dtype=np.float32)
        bobs_block = np.broadcast_to(block[:, None, :], (*obs_bobs.shape[:2], block.shape[-1]))
        return self._replace(obs_alice, block), self._replace(obs_bobs, bobs_block)

    def observations(self, obs_alice, obs_bobs, eve_hist=None):
        """obs_alice [B, Da], obs_bobs [B, J, Db], eve_hist [B, M, Z, 4] (default: read from
        obs_alice) -> (obs_alice' [B, Da'], obs_bobs' [B, J, Db'])."""
        return self._with_block(obs_alice, obs_bobs, self._block_for(obs_alice, eve_hist))

    def apply(self, obs_alice, obs_bobs, state, eve_hist=None):
        """`observations` and `state` at once, sharing one estimate call."""
        block = self._block_for(obs_alice, eve_hist)
        return (*self._with_block(obs_alice, obs_bobs, block), self._replace(state, block))

    def state(self, state, eve_hist=None):
        """state [B, Ds], eve_hist [B, M, Z, 4] (default: read from the state) -> [B, Ds']."""
        state = np.asarray(state, dtype=np.float32)
        return self._replace(state, self.estimates(self._histories(state) if eve_hist is None else eve_hist))

    def _checked(self, agent, obs):
        obs = np.asarray(obs, dtype=np.float32)
        if agent not in self.raw_observation_layouts:
            raise KeyError(f"unknown agent {agent!r}; the scenario's agents are {list(self.raw_observation_layouts)}")
        expected = len(self.raw_observation_layouts[agent])
        if obs.shape != (expected,):
            raise ValueError(f"observation of {agent!r} must have shape ({expected},), got {obs.shape}")
        return obs

    def observation(self, agent, obs):
        """One agent's observation [D] -> [D'], from the histories it carries itself."""
        obs = self._checked(agent, obs)
        return self._replace(obs[None], self.estimates(self._histories(obs[None])))[0]

    def agent_observations(self, observations):
        """Every agent's observation of one copy, ``{agent: [D]}`` (the PettingZoo form) ->
        ``({agent: [D']}, block [M * 4])``: one estimate call, on the histories of the first
        observation (every UAV sees the same), each result equal to `observation`'s."""
        observations = {agent: self._checked(agent, obs) for agent, obs in observations.items()}
        if not observations:
            raise ValueError("no observations to transform")
        first = next(iter(observations.values()))
        block = self.estimates(self._histories(first[None]))
        return {agent: self._replace(obs[None], block)[0] for agent, obs in observations.items()}, block[0]
