"""Trained policies loaded from a checkpoint: decentralised (each UAV from its own observation)
and centralised (any actor layout, from the simulator's batched vectors)."""

from dataclasses import dataclass

import numpy as np
import torch

from ..scenario import scenario_from_dict
from .actors import ActorSpec
from .agent import Agent
from .algorithms import algorithm, config_from_dict
from .checkpoint import checkpoint_path, load_training_checkpoint
from .normaliser import RunningNormaliser


@dataclass
class Trained:
    """What a checkpoint holds, rebuilt: the agent, its input normalisers and predictor, the
    scenario it was trained on, and the raw checkpoint."""

    agent: Agent
    normalisers: dict
    predictor: object
    scenario: object
    saved: dict

    def inputs(self, scenario=None):
        """The network inputs for `scenario` (default: the training scenario); it must have the
        same agents and Eves as the training scenario."""
        from .trainer import build_inputs

        scenario = scenario or self.scenario
        if scenario.jamming != self.scenario.jamming:
            raise ValueError(f"the checkpoint was trained with jamming {'on' if self.scenario.jamming else 'off'}: "
                             f"it cannot drive {scenario.name} with jamming {'on' if scenario.jamming else 'off'} "
                             "(its actors are those of the UAVs it was trained with; train with the same "
                             "--no-jamming setting)")
        inputs = build_inputs(scenario, self.predictor, self.saved["train_config"].get("budget_share", False))
        if inputs.dims != {k: n.mean.shape[0] for k, n in self.normalisers.items()}:
            raise ValueError(f"{scenario.name}: its agents, Eves or history length differ "
                             f"from those the checkpoint was trained on ({self.scenario.name})")
        return inputs


def load_trained(path, device="cpu"):
    """A `Trained` rebuilt from a checkpoint file or run folder."""
    from .trainer import build_inputs

    saved = load_training_checkpoint(path, device)
    scenario = scenario_from_dict(saved["scenario"], source=f"{checkpoint_path(path)} (checkpoint)")
    predictor = None
    if saved["predictor"] is not None:
        from .predictor import EvePredictor

        predictor = EvePredictor.from_config(saved["predictor"]["config"], saved["predictor"]["state_dict"])
    inputs = build_inputs(scenario, predictor, saved["train_config"].get("budget_share", False))
    algo = algorithm(saved["train_config"]["algo"])
    specs = [ActorSpec(**spec) for spec in saved["agent"]["actor_specs"]]
    config = config_from_dict(algo.agent_class.config_class, saved["agent"]["config"])
    agent = algo.build(inputs.dims["state"], specs, config, device)
    agent.load_state_dict(saved["agent"]["networks"])
    agent.eval()
    normalisers = {}
    for key, state in saved["normalisers"].items():
        normalisers[key] = RunningNormaliser(inputs.dims[key])
        normalisers[key].load_state_dict(state)
    return Trained(agent, normalisers, predictor, scenario, saved)


class DecentralisedPolicy:
    """Each UAV acts from its own observation only (centralised training, decentralised execution).

    >>> policy = DecentralisedPolicy.load("runs/approach")
    >>> action = policy.act("bob_0", observations["bob_0"])

    `deterministic=True` takes the policy's mean (SAC: tanh of the mean action;
    SAC-CVAE: the decoded mean latent under the optimal condition zeta* = 1);
    False samples.  Needs a checkpoint trained with the `per-agent` actor layout.
    """

    def __init__(self, agent, inputs, normalisers, scenario, deterministic=True):
        if any(spec.input_key != spec.name for spec in agent.actor_specs):
            raise ValueError("this checkpoint has a joint actor, which reads the global state: it cannot act "
                             "from one UAV's observation (train with --actor per-agent)")
        self.agent, self.inputs, self.normalisers = agent, inputs, normalisers
        self.scenario = scenario
        self.deterministic = deterministic
        self.agents = [spec.name for spec in agent.actor_specs]
        self._specs = {spec.name: spec for spec in agent.actor_specs}

    @classmethod
    def load(cls, path, deterministic=True, device="cpu"):
        trained = load_trained(path, device)
        return cls(trained.agent, trained.inputs(), trained.normalisers, trained.scenario, deterministic)

    @torch.no_grad()
    def act(self, agent, observation):
        """The action [dx, dy, dz, p] (float32, in [-1, 1]) of `agent` given its own observation."""
        if agent not in self._specs:
            raise KeyError(f"unknown agent {agent!r}; this policy drives {self.agents}")
        x = torch.as_tensor(self.inputs.agent(agent, observation), device=self.agent.device).unsqueeze(0)
        x = self.normalisers[agent](x)
        action = self.agent.single_actor_action(self._specs[agent], x, self.deterministic)
        return action.squeeze(0).cpu().numpy().astype(np.float32)

    def act_all(self, observations):
        """{agent: action} for a PettingZoo observations dict, each from its own observation."""
        return {agent: self.act(agent, obs) for agent, obs in observations.items()}
