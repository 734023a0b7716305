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
from ..learning.checkpoint import read_tensor_tree
from ..learning.trained import check_state_dict
from ..runs.folder import TORCHRL_POLICY_NAME
from ..scenario import scenario_from_dict
from ..validation import parse_config, shown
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
    scenario it was trained on.

    The file is a safetensors file (`marjam.files.write_tensors`: tensors and JSON only, its
    checksum verified), whatever its name says; one written before (a ``torch.save`` archive) is
    still read, with ``weights_only=True`` (no code runs) and a warning that it cannot be
    verified.  Either way its configs are validated and the actor's weights checked against the
    actor they fill (names, shapes, dtypes, finite values) before they are loaded: a bad file is
    refused (`BadFile`) naming it and the key or tensor."""
    path = Path(folder) / TORCHRL_POLICY_NAME
    if not path.is_file():
        raise BadFile(f"{path}: no such file: not the folder of a finished TorchRL run")
    saved = _read_policy_file(path, device)
    if not isinstance(saved, dict) or not all(isinstance(saved.get(k), dict) for k in ("algorithm", "scenario", "actor")):
        raise BadFile(f"{path}: expected a mapping with algorithm, scenario and actor (not a complete TorchRL policy file)")
    name = saved["algorithm"].get("name")
    if name not in EXTERNAL_ALGORITHMS:
        raise BadFile(f"{path}: algorithm.name: {shown(name)}: not one of {', '.join(EXTERNAL_ALGORITHMS)}")
    algorithm = EXTERNAL_ALGORITHMS[name]
    config = algorithm.config(str(path), **{k: v for k, v in saved["algorithm"].items() if k != "name"})
    scenario = scenario_from_dict(saved["scenario"], str(path))
    actor = algorithm.actor(scenario, config, device)
    own = actor.state_dict()
    check_state_dict(saved["actor"], own, path, "actor")
    # the plain entries (a TensorDict's batch size, a list once read back) checked equal: the actor's own
    actor.load_state_dict({k: v if isinstance(own[k], torch.Tensor) else own[k] for k, v in saved["actor"].items()})
    return TorchRLPolicy(actor, name=algorithm.name), scenario


def _read_policy_file(path, device):
    """What `torchrl_policy.pt` holds: a safetensors tree, or an older torch archive read safely."""
    return read_tensor_tree(path, "TorchRL policy file", device,
                            "a TorchRL policy file written before marjam kept checksums (a torch archive)")


def load_torchrl_policy(folder, device="cpu"):
    """The policy a TorchRL learner's run folder ended with (`load_torchrl_run`)."""
    return load_torchrl_run(folder, device)[0]


__all__ = ["EXTERNAL_ALGORITHMS", "ExternalAlgorithm", "load_torchrl_policy", "load_torchrl_run",
           "train_external"]
