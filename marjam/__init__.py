"""marjam: secure low-altitude maritime communication via intelligent UAV jamming."""

from .env import MarjamParallelEnv, env, parallel_env
from .scenario import Scenario, ScenarioError, load_scenario, shipped_scenarios
from .sim.simulator import BatchedSimulator

__all__ = ["BatchedSimulator", "DDPGConfig", "DecentralisedPolicy", "MarjamParallelEnv", "PPOConfig", "SACCVAEConfig",
           "SACConfig", "Scenario", "ScenarioError", "TD3Config", "TrainConfig", "Trainer", "env", "load_scenario",
           "parallel_env", "shipped_scenarios", "train"]
__version__ = "0.1.0"

_LEARNING = {"DecentralisedPolicy", "Trainer", "TrainConfig", "SACConfig", "SACCVAEConfig", "DDPGConfig", "TD3Config",
             "PPOConfig", "train"}


def __getattr__(name):
    # The learning side imports torch; load it only when asked for (PEP 562).
    if name in _LEARNING:
        from . import learning

        return getattr(learning, name)
    raise AttributeError(f"module 'marjam' has no attribute {name!r}")
