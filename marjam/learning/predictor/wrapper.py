"""The PettingZoo environment seen through the Eve predictor: `EveEstimateWrapper`."""

from pettingzoo.utils.wrappers import BaseParallelWrapper

from ...episodes import ESTIMATE_KINDS, estimates_and_kinds
from ...sim.layout import eve_names
from .transform import EveEstimateTransform


class EveEstimateWrapper(BaseParallelWrapper):
    """`marjam.parallel_env` with each Eve's history replaced by the predictor's estimate, as the
    networks read it (`EveEstimateTransform`), so a plain PettingZoo loop runs a trained predictor.

    >>> env = EveEstimateWrapper(marjam.parallel_env("approach", seed=0), predictor)
    >>> observations, infos = env.reset(seed=1)
    >>> infos["alice"]["eve_estimates"]["eve_0"]   # {'position_m': [x, y, z], 'kind': 'observed'}

    `env`: a `marjam.env.MarjamParallelEnv` (or a wrapper of one keeping its layouts);
    `predictor`: an `EvePredictor` built for its scenario, or an `EveEstimateTransform`.

    - Observations: every agent's vector with its trailing ``M x Z x 4`` history entries
      replaced by ``M x 4``: ``eve_m.est.{x,y,z}_m``, ``eve_m.seen`` (the observation when
      Eve m is seen this slot, the LSTM's prediction otherwise), float32; equal to
      ``transform.observation(agent, raw)``.  `observation_space`, `observation_layouts`,
      `state_space`, `state_layout` and `state()` are the transform's.
    - ``infos[agent]["eve_estimates"]``, also after `reset`: for each Eve,
      ``{"position_m": [x, y, z], "kind": k}`` with k ``"observed"`` (seen this slot) or
      ``"predicted"`` (the LSTM; it always has an estimate, so never ``"none"``), the kinds of
      `marjam.episodes.ESTIMATE_KINDS` and the arrays an evaluation records.  It replaces the
      raw environment's entry, the last observed position or None.
    - Actions, rewards, terminations and truncations are the environment's; its
      ``render_mode="human"`` stream shows these estimates (the wrapper sets the environment's
      `estimator`).
    """

    def __init__(self, env, predictor):
        super().__init__(env)
        base = env.unwrapped
        transform = (predictor if isinstance(predictor, EveEstimateTransform)
                     else EveEstimateTransform(base.scenario, predictor))
        for agent in env.possible_agents:
            raw = env.observation_space(agent).shape
            if raw != (len(transform.raw_observation_layouts.get(agent, ())),):
                raise ValueError(f"the transform (scenario {transform.scenario.name!r}) does not fit this "
                                 f"environment: {agent!r} observes {raw} entries")
        self.transform = transform
        self.observation_layouts = transform.observation_layouts
        self.state_layout = transform.state_layout
        self.state_space = transform.state_space()
        self._observation_spaces = {agent: transform.observation_space(agent) for agent in env.possible_agents}
        self._eves = eve_names(transform.scenario)
        base.estimator = transform

    def observation_space(self, agent):
        return self._observation_spaces[agent]

    def reset(self, seed=None, options=None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._estimated(observations, infos)

    def step(self, actions):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        observations, infos = self._estimated(observations, infos)
        return observations, rewards, terminations, truncations, infos

    def state(self):
        return self.transform.state(self.env.state()[None])[0]

    def _estimated(self, observations, infos):
        observations, block = self.transform.agent_observations(observations)
        seen = block.reshape(len(self._eves), 4)[:, 3] > 0.5
        estimate, kind = estimates_and_kinds(block[None], seen[None])
        entries = [(eve, estimate[0, m].tolist(), ESTIMATE_KINDS[int(kind[0, m])]) for m, eve in enumerate(self._eves)]
        infos = {agent: {**info, "eve_estimates": {eve: {"position_m": list(position), "kind": k}
                                                    for eve, position, k in entries}}
                 for agent, info in infos.items()}
        return observations, infos

    def __repr__(self):
        return f"EveEstimateWrapper<{self.env}>"

