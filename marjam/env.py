"""The PettingZoo environment: a thin layer over a one-copy `BatchedSimulator`."""

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from .scenario import load_scenario
from .sim.simulator import BatchedSimulator


class MarjamParallelEnv(ParallelEnv):
    """Alice (relay) and the jammers `bob_0` ... as PettingZoo agents sharing one team reward.

    Observations and the state are float32 vectors laid out as `marjam.sim.layout`
    documents (`observation_layout(agent).names`, `state_layout.names`);
    actions are ``Box(-1, 1, (4,))``: ``[dx, dy, dz, p]``
    (docs/MODEL.md, "Actions and hard constraints").  Episodes are
    truncated after N slots.  Every agent's `infos` entry holds the same
    metrics of the slot (docs/MODEL.md, "What every step reports"); after `reset` it
    holds ``positions`` only.

    ``render_mode="human"`` streams every slot to rerun (`marjam.viz.rerun`): a
    viewer is spawned where one can open; where none can (no display), the
    environment says so on stderr and serves the stream for a web viewer
    instead; each Eve's estimate there is `estimator`'s (an object with
    ``estimates(eve_hist)``, see `marjam.episodes.EpisodeRecorder.begin`;
    `marjam.learning.predictor.EveEstimateWrapper` sets its LSTM transform), by
    default (None) the last observation, held.  ``"ansi"``: `render()` returns
    the slot's metrics as one line.
    """

    metadata = {"name": "marjam_v0", "render_modes": ["ansi", "human"], "is_parallelizable": True}

    def __init__(self, scenario, seed=None, render_mode=None):
        self.scenario = load_scenario(scenario)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self._seed = seed
        self._sim = BatchedSimulator(self.scenario, 1, seed=seed, autoreset=False)
        self.possible_agents = list(self._sim.agents)
        self.agents = []
        self.observation_layouts = self._sim.observation_layouts
        self.state_layout = self._sim.state_layout
        self._observation_spaces = {a: spaces.Box(lay.low, lay.high, dtype=np.float32)
                                    for a, lay in self.observation_layouts.items()}
        self._action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self.state_space = spaces.Box(self.state_layout.low, self.state_layout.high, dtype=np.float32)
        self._actions = np.zeros((1, len(self.possible_agents), 4))
        self._reset_once = False
        self._last_info = {}
        self._recording = self._recorder = None
        self.estimator = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._observation_spaces[agent]

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._action_space

    @property
    def simulator(self):
        """The underlying one-copy simulator (read it, do not step it)."""
        return self._sim

    def reset(self, seed=None, options=None):
        # reset(seed) wins over the constructor's seed, which won over the file's.
        if seed is not None:
            self._sim.seed(seed)
        self._sim.reset()
        if self.render_mode == "human":
            self._stream_episode()
        self.agents = list(self.possible_agents)
        self._reset_once = True
        info = {"positions": self._sim.positions(0)}
        self._last_info = info
        return self._observations(), {a: dict(info) for a in self.agents}

    def checked_action(self, agent, action):
        """`action` of `agent` as a float64 [dx, dy, dz, p], or a `ValueError` saying what is wrong
        with it (its shape, a NaN or an infinity), the state untouched."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (4,):
            raise ValueError(f"action of agent {agent!r} must have shape (4,) ([dx, dy, dz, p]), "
                             f"got {action.shape}")
        if not np.isfinite(action).all():
            raise ValueError(f"action of agent {agent!r} is not finite: {action.tolist()}; the state is unchanged")
        return action

    def step(self, actions):
        if not self._reset_once:
            raise RuntimeError("step() before reset(): call reset() first")
        if not self.agents:
            raise RuntimeError("the episode has ended: call reset()")
        for u, agent in enumerate(self.possible_agents):
            if agent not in actions:
                raise ValueError(f"no action for agent {agent!r}; actions are needed for {self.agents}")
            action = np.asarray(actions[agent], dtype=np.float64)
            if action.shape != (4,):
                raise ValueError(f"action of agent {agent!r} must have shape (4,) ([dx, dy, dz, p]), "
                                 f"got {action.shape}")
            self._actions[0, u] = action  # a scratch buffer: the state moves only in the step below
        if len(actions) > len(self.possible_agents):
            extra = next(agent for agent in actions if agent not in self.possible_agents)
            raise ValueError(f"action for {extra!r}, not an agent of this environment; its agents are "
                             f"{self.possible_agents}")
        # the simulator refuses a NaN or an infinity, naming the agent, before anything moves
        result = self._sim.step(self._actions)
        if self._recorder is not None:
            self._recorder.record(self._sim)
        info = self._sim.info(0)
        self._last_info = info
        reward = float(result.reward[0])
        done = bool(result.truncated[0])
        agents = self.agents
        observations = self._observations()
        rewards = {a: reward for a in agents}
        terminations = {a: False for a in agents}
        truncations = {a: done for a in agents}
        infos = {a: dict(info) for a in agents}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self):
        obs = {"alice": self._sim.obs_alice[0].copy()}
        for j, agent in enumerate(self.possible_agents[1:]):
            obs[agent] = self._sim.obs_bobs[0, j].copy()
        return obs

    def state(self):
        """The global state of `marjam.sim.layout.state_layout`, float32."""
        return self._sim.state[0].copy()

    def render(self):
        if self.render_mode != "ansi":  # "human" already streamed the slot to rerun in step()
            return None
        info = self._last_info
        if "secrecy_rate" not in info:
            return f"slot 0: positions {info.get('positions')}"
        return (f"slot {info['slot']}: secrecy {info['secrecy_rate']:.3f} bit/s/Hz, "
                f"R_M {info['rate_mu']:.3f} bit/s/Hz, energy {sum(info['energy_j'].values()):.1f} J, "
                f"reward {info['reward']:.4f}")

    def _stream_episode(self):
        """Start logging the new episode to rerun (opening the viewer or the server the first time)."""
        from .episodes import EpisodeRecorder
        from .viz.rerun import open_logger

        if self._recording is None:
            self._recording, _, logger = open_logger("spawn")
            self._recorder = EpisodeRecorder([logger.log_row])
        self._recorder.begin(self._sim, self._sim.base_seed, "env", self.estimator)

    def close(self):
        if self._recording is not None:
            self._recording.flush()
            self._recording.disconnect()
            self._recording = self._recorder = None


def parallel_env(scenario="approach", seed=None, render_mode=None):
    """The `ParallelEnv` of a scenario (a path, the name of a shipped scenario, or a `Scenario`)."""
    return MarjamParallelEnv(scenario, seed=seed, render_mode=render_mode)


class _AECWrapper(parallel_to_aec_wrapper):
    """PettingZoo's AEC form of a parallel env, refusing a bad action when it is given: PettingZoo
    keeps each agent's action until the last one's and steps then, so a NaN given by the first agent
    would fail every later step until reset().  Refused at once, the agent can act again."""

    def step(self, action):
        agent = self.agent_selection
        if not (self.terminations.get(agent) or self.truncations.get(agent)):
            action = self.env.checked_action(agent, action)
        super().step(action)


def env(scenario="approach", seed=None, render_mode=None):
    """The AEC form of `parallel_env` (PettingZoo's `parallel_to_aec`, a bad action refused at once)."""
    return OrderEnforcingWrapper(_AECWrapper(parallel_env(scenario, seed=seed, render_mode=render_mode)))
