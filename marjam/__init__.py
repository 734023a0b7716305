"""marjam: secure low-altitude maritime communication via intelligent UAV jamming."""

from .env import MarjamParallelEnv, env, parallel_env
from .scenario import Scenario, ScenarioError, load_scenario, shipped_scenarios
from .simulator import BatchedSimulator

__all__ = ["BatchedSimulator", "MarjamParallelEnv", "Scenario", "ScenarioError", "env", "load_scenario",
           "parallel_env", "shipped_scenarios"]
__version__ = "0.1.0"
