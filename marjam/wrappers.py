"""Small wrappers, each changing one thing about how the environment is seen."""

import gymnasium
import numpy as np
from gymnasium import spaces

from .env import parallel_env
from .policies import Policy
from .validation import integer


class JointGymEnv(gymnasium.Env):
    """The team as one single-agent gymnasium environment: the global state in, the joint action out.

    A thin wrapper over `marjam.parallel_env` (its seeding and resets, its episodes step for
    step).  Observation: the global state of `marjam.sim.layout.state_layout` (float32, the
    parallel env's `state()`).  Action: ``Box(-1, 1, (4 U,))``, the UAVs' ``[dx, dy, dz, p]`` one
    after another in agent order.  Reward: the shared team reward.  Truncated after N slots,
    never terminated.  `info` holds the slot's metrics (docs/MODEL.md, "What every step reports").
    For libraries that expect a single agent (Stable-Baselines3 and the like).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="approach", seed=None):
        self.parallel = parallel_env(scenario, seed=seed)
        """The wrapped `marjam.env.MarjamParallelEnv` (read it; stepping it skips this view)."""
        self.scenario = self.parallel.scenario
        self.agents = list(self.parallel.possible_agents)
        self.observation_space = self.parallel.state_space
        self.action_space = spaces.Box(-1.0, 1.0, (4 * len(self.agents),), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        _, infos = self.parallel.reset(seed=seed, options=options)
        return self.parallel.state(), infos[self.agents[0]]

    def step(self, action):
        actions = np.asarray(action, dtype=np.float64).reshape(len(self.agents), 4)
        _, rewards, _, truncations, infos = self.parallel.step(dict(zip(self.agents, actions)))
        first = self.agents[0]  # every agent has the team's reward, end and metrics
        return self.parallel.state(), rewards[first], False, truncations[first], infos[first]


class JointActionPolicy(Policy):
    """A controller of the joint view as a `marjam.policies.Policy`, for `marjam.evaluation.evaluate`.

    `act_joint` maps global states ``[B, D_state]`` (float32, the `JointGymEnv`
    observation) to joint actions ``[B, 4 U]`` (the `JointGymEnv` action); e.g. a
    Stable-Baselines3 model trained on `JointGymEnv`:
    ``JointActionPolicy(lambda states: model.predict(states, deterministic=True)[0], "sb3-sac")``.
    """

    def __init__(self, act_joint, name="joint"):
        self.act_joint = act_joint
        self.name = name

    def act(self, obs_alice, obs_bobs, state):
        joint = np.asarray(self.act_joint(state), dtype=np.float64)
        return joint.reshape(len(state), -1, 4)  # the simulator checks U and clips to [-1, 1]


def parameter_sharing_vec_env(scenario="approach", copies=1, seed=None, agent_indicator=False):
    """`copies` environments x U agents as one Stable-Baselines3 `VecEnv` of ``copies * U`` rows, for
    training one policy shared by every agent (SuperSuit's parameter sharing).

    Row ``c * U + u`` is agent u (``alice``, ``bob_0`` ...) of copy c.  Observations are
    zero-padded to the largest agent observation (`pad_observations_v0`); with
    `agent_indicator` a one-hot of the agent follows (`agent_indicator_v0`, valued at the
    observation space's largest bound, not 1).  Actions are every agent's ``Box(-1, 1, (4,))``;
    every row gets the team reward.  The episode's end after N slots is reported as done with
    no ``TimeLimit.truncated``, so SB3 does not bootstrap past it (the observation carries the
    slot).  Copy c starts from ``reset(seed=seed + c)`` (or ``s + c`` after ``seed(s)``, which
    ``PPO(..., seed=s)`` calls); ``seed=None`` draws one, since SuperSuit's copies are clones of
    one environment and, unseeded, would replay each other step for step.  One process: SuperSuit's
    multi-process variant (``num_cpus > 1``) seeds worker w ``seed + w`` and its copies ``+ c`` on
    top, so copies of neighbouring workers would share seeds.  Needs stable-baselines3
    (``pip install marjam[sb3]``).
    """
    import supersuit as ss
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    env = ss.pad_observations_v0(parallel_env(scenario))
    if agent_indicator:
        env = ss.agent_indicator_v0(env, type_only=False)
    # base_class="stable_baselines3" is SB3VecEnvWrapper(vec); here the seeding fix goes in between
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), int(copies), base_class="gymnasium")
    if seed is None:
        seed = int(np.random.default_rng().integers(2**31))
    return SB3VecEnvWrapper(_SeededAtNextReset(vec, seed))


class _SeededAtNextReset:
    """SuperSuit's `ConcatVecEnv` with the ``seed(seed)`` that its SB3 wrapper calls on it.

    SB3 seeds a model's environment with ``env.seed(seed)`` (`BaseAlgorithm.set_random_seed`,
    for ``PPO(..., seed=s)``); SuperSuit 3.11's `SB3VecEnvWrapper` passes that on to its
    `ConcatVecEnv`, a gymnasium vector env with no `seed` (gymnasium seeds through
    ``reset(seed=...)``), so ``PPO(..., seed=s)`` and ``reset(seed=s)`` raised AttributeError.
    Here the seed is kept for the next reset, as SB3's own vector envs do; the concatenated env
    then resets copy c with ``seed + c``.  Everything else is the wrapped env's.
    """

    def __init__(self, venv, seed):
        self.venv = venv
        self._next_seed = seed
        self._agents = venv.num_envs // len(venv.vec_envs)

    def __getattr__(self, name):
        return getattr(self.venv, name)

    def seed(self, seed=None):
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31))
        self._next_seed = integer(seed, "seed", minimum=0)
        return [self._next_seed + row // self._agents for row in range(self.venv.num_envs)]

    def reset(self, seed=None, options=None):
        seed = self._next_seed if seed is None else seed
        self._next_seed = None
        return self.venv.reset(seed=seed, options=options)
