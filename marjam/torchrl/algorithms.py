"""TorchRL's learners by the names experiment files use, and their run folders read back.

=============== ================================= ==============================================
name            trainer (config)                  what
=============== ================================= ==============================================
torchrl-mappo   `train_mappo` (`MAPPOConfig`)     TorchRL's MAPPO: `ClipPPOLoss`, centralised V(s)
torchrl-masac   `train_masac` (`MASACConfig`)     TorchRL's multi-agent SAC: `SACLoss` per group
=============== ================================= ==============================================

`marjam.experiments` trains them into run folders like every other learner (`train_external`),
and `marjam report` reads their folders like any other.
"""

from dataclasses import dataclass
from pathlib import Path

import torch

from ..errors import BadFile, InvalidConfig
from ..runs.folder import TORCHRL_POLICY_NAME
from ..scenario import scenario_from_dict
from ..validation import parse_config
from .mappo import MAPPOConfig, train_mappo
from .masac import MASACConfig, train_masac
from .networks import untrained_actor
from .policy import TorchRLPolicy


@dataclass(frozen=True)
class ExternalAlgorithm:
    name: str
    config_class: type
    train: object
    """``train(scenario, config, train, out, progress) -> (TorchRLPolicy, final evaluation)``."""
    actor: object
    """``actor(scenario, config, device) -> module``: the untrained actor, to load weights into."""

    def config(self, source=None, **changes):
        """This algorithm's typed config with `changes` validated (`marjam.validation`); a refusal
        (`InvalidConfig`) names `source` and the field."""
        return parse_config(self.config_class, changes, source or f"algorithm {self.name}", error=InvalidConfig)


EXTERNAL_ALGORITHMS = {a.name: a for a in (
    ExternalAlgorithm("torchrl-mappo", MAPPOConfig, train_mappo, untrained_actor),
    ExternalAlgorithm("torchrl-masac", MASACConfig, train_masac, untrained_actor),
)}


def train_external(name, scenario, train, algo_config, out=None, progress=False):
    """Train the TorchRL learner `name` into the run folder `out`; returns its `TorchRLPolicy` and
    the env step that policy comes from (``eval.json``'s ``policy_env_steps``)."""
    policy, final = EXTERNAL_ALGORITHMS[name].train(scenario, algo_config, train, out=out, progress=progress)
    return policy, final["policy_env_steps"]


def load_torchrl_run(folder, device="cpu"):
    """(policy, scenario) of a TorchRL learner's run folder: the policy it ended with (its
    ``torchrl_policy.pt``), as a `TorchRLPolicy` for `marjam.evaluation.evaluate`, and the
    scenario it was trained on."""
    path = Path(folder) / TORCHRL_POLICY_NAME
    if not path.is_file():
        raise BadFile(f"{path}: no such file: not the folder of a finished TorchRL run")
    saved = torch.load(path, map_location=device, weights_only=True)
    algorithm = EXTERNAL_ALGORITHMS[saved["algorithm"]["name"]]
    config = algorithm.config(str(path), **{k: v for k, v in saved["algorithm"].items() if k != "name"})
    scenario = scenario_from_dict(saved["scenario"], str(path))
    actor = algorithm.actor(scenario, config, device)
    actor.load_state_dict(saved["actor"])
    return TorchRLPolicy(actor, name=algorithm.name), scenario


def load_torchrl_policy(folder, device="cpu"):
    """The policy a TorchRL learner's run folder ended with (`load_torchrl_run`)."""
    return load_torchrl_run(folder, device)[0]


__all__ = ["EXTERNAL_ALGORITHMS", "ExternalAlgorithm", "load_torchrl_policy", "load_torchrl_run",
           "train_external"]
