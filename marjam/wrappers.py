"""Small wrappers, each changing one thing about how the environment is seen."""

import gymnasium
import numpy as np
from gymnasium import spaces

from .policies import Policy
from .scenario import load_scenario
from .simulator import BatchedSimulator


class JointGymEnv(gymnasium.Env):
    """The team as one single-agent gymnasium environment: the global state in, the joint action out.

    Observation: the global state of `marjam.layout.state_layout` (float32).
    Action: ``Box(-1, 1, (4 U,))``, the UAVs' ``[dx, dy, dz, p]`` one after another in
    agent order.  Reward: the shared team reward.  Truncated after N slots, never
    terminated.  `info` holds the slot's SPEC 9 metrics.  For libraries that expect a
    single agent (Stable-Baselines3 and the like).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="approach", seed=None):
        self.scenario = load_scenario(scenario)
        self._sim = BatchedSimulator(self.scenario, 1, seed=seed, autoreset=False)
        self.agents = list(self._sim.agents)
        layout = self._sim.state_layout
        self.observation_space = spaces.Box(layout.low, layout.high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (4 * len(self.agents),), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self._sim.seed(seed)
        self._sim.reset()
        return self._sim.state[0].copy(), {"positions": self._sim.positions(0)}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(1, len(self.agents), 4)
        result = self._sim.step(action)
        return (self._sim.state[0].copy(), float(result.reward[0]), False, bool(result.truncated[0]),
                self._sim.info(0))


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

