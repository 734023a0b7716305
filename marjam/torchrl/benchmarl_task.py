"""marjam as a BenchMARL task, so that BenchMARL's algorithms (MAPPO, MASAC, ...) train on it.

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from marjam.torchrl.benchmarl_task import MarjamTask

    Experiment(task=MarjamTask("approach"), algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
               seed=0, config=ExperimentConfig.get_from_yaml()).run()

BenchMARL builds its environments through the task (`get_env_fun`: a `MarjamTorchEnv` of
``num_envs`` copies seeded ``seed`` ...), reads the groups (``alice``, ``jammers``), the
observations and the global state (``"state"``, which its centralised critics read) from the
env's specs.  Needs BenchMARL (``pip install benchmarl``).  BenchMARL's own evaluations are its
own; `marjam.torchrl.TorchRLPolicy` plays its trained policy (``experiment.policy``) under
marjam's protocol.
"""

from torchrl.data import Composite

try:
    from benchmarl.environments.common import TaskClass
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(f"marjam.torchrl.benchmarl_task needs BenchMARL ({exc}): pip install 'benchmarl>=1.5'") from None

from ..scenario import load_scenario
from .env import MarjamTorchEnv


class MarjamTask(TaskClass):
    """A marjam scenario (a `Scenario`, a file or a shipped name) as a BenchMARL task.

    `config` may hold ``scenario`` (the scenario, default `name`).  Continuous actions only."""

    def __init__(self, name="approach", config=None):
        super().__init__(str(getattr(name, "name", name)), dict(config or {}))
        self.scenario = load_scenario(self.config.get("scenario", name))

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        if not continuous_actions:
            raise ValueError("marjam's actions are continuous ([dx, dy, dz, p] in [-1, 1])")
        scenario = self.scenario
        return lambda: MarjamTorchEnv(scenario, num_envs=num_envs, seed=seed, device=device, parallel=False)

    def supports_continuous_actions(self):
        return True

    def supports_discrete_actions(self):
        return False

    def max_steps(self, env):
        return self.scenario.time.slots

    def has_render(self, env):
        return False

    def group_map(self, env):
        return env.group_map

    def observation_spec(self, env):
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        return spec

    def state_spec(self, env):
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def info_spec(self, env):
        return None

    def action_spec(self, env):
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env):
        return None

    @staticmethod
    def env_name():
        return "marjam"
