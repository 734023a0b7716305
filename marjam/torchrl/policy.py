"""A TorchRL policy as a `marjam.policies.Policy`, so that `marjam.evaluation.evaluate` plays it."""

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..policies import Policy
from .env import ALICE_GROUP, JAMMER_GROUP


class TorchRLPolicy(Policy):
    """Plays a TorchRL policy of `MarjamTorchEnv`'s keys on the simulator's batches, as
    `marjam.wrappers.JointActionPolicy` plays a Stable-Baselines3 model.

    `module` (a `tensordict.nn.TensorDictModule`, e.g. the actors of `train_mappo`) reads
    ``(group, "observation")`` and ``"state"`` and writes ``(group, "action")`` for the groups of
    `MarjamTorchEnv` (``"alice"``; ``"jammers"`` when the scenario has any).  It runs under
    `exploration` (``DETERMINISTIC``: a stochastic actor's mean action, as docs/MODEL.md,
    "Evaluation protocol", asks) without gradients, on the device of its parameters.  `evaluate(scenario, TorchRLPolicy(...))`
    then gives the numbers every other method of marjam is compared by.
    """

    def __init__(self, module, name="torchrl", exploration=ExplorationType.DETERMINISTIC):
        self.module = module
        self.name = name
        self.exploration = exploration
        parameter = next(iter(module.parameters()), None)
        self.device = parameter.device if parameter is not None else torch.device("cpu")

    def act(self, obs_alice, obs_bobs, state):
        B = len(obs_alice)
        groups = {ALICE_GROUP: obs_alice[:, None, :]}
        if obs_bobs.shape[1]:
            groups[JAMMER_GROUP] = obs_bobs
        td = TensorDict({g: TensorDict({"observation": torch.as_tensor(np.ascontiguousarray(o))},
                                       batch_size=(B, o.shape[1])) for g, o in groups.items()},
                        batch_size=(B,))
        td.set("state", torch.as_tensor(np.ascontiguousarray(state)))
        td = td.to(self.device)
        with torch.no_grad(), set_exploration_type(self.exploration):
            td = self.module(td)
        actions = torch.cat([td.get((g, "action")) for g in groups], dim=1)
        return actions.to("cpu", torch.float64).numpy()  # [B, U, 4]; the simulator clips to [-1, 1]
