"""Trained policies loaded from a checkpoint: decentralised (each UAV from its own observation)
and centralised (any actor layout, from the simulator's batched vectors)."""

from dataclasses import asdict, dataclass

import numpy as np
import torch

from ..errors import BadFile
from ..policies import Policy
from ..runs.settings import TrainConfig
from ..scenario import scenario_from_dict
from ..validation import parse_config, shown
from .actor_critic import ActorCritic
from .actors import actor_specs
from .algorithms import algorithm, config_from_dict
from .checkpoint import checkpoint_path, load_training_checkpoint
from .inputs import build_inputs
from .learners import normalise
from .normaliser import RunningNormaliser


@dataclass
class Trained:
    """A learning run's model: the scenario and configs it was built for, the agent, its input
    normalisers and Eve predictor.  `build` is the one construction path: a fresh run, a resumed
    one (`Trainer.resume`) and a loaded policy (`load_trained`) all come from it; a checkpoint's
    states are then loaded into what it built (`from_checkpoint`)."""

    scenario: object
    config: object
    """The run's `TrainConfig`."""
    algo_config: object
    predictor: object
    agent: ActorCritic
    normalisers: dict
    saved: dict = None
    """The checkpoint it was loaded from, if any."""

    @classmethod
    def build(cls, scenario, config, algo_config, predictor=None, device="cpu"):
        """Fresh networks and normalisers for `scenario` under `config` (a resolved `TrainConfig`)."""
        inputs = build_inputs(scenario, predictor, config.budget_share)
        specs = actor_specs(config.actor, inputs.dims, inputs.agents)
        agent = algorithm(config.algo).build(inputs.dims["state"], specs, algo_config, device)
        normalisers = {k: RunningNormaliser(d) for k, d in inputs.dims.items()}
        return cls(scenario, config, algo_config, predictor, agent, normalisers)

    @staticmethod
    def configs(saved, source):
        """(TrainConfig, algorithm config, Scenario) of a checkpoint, each validated; `source` names it."""
        config = parse_config(TrainConfig, {"budget_share": False, **saved["train_config"]}, f"{source} (train_config)")
        algo_config = config_from_dict(algorithm(config.algo).agent_class.config_class, saved["agent"]["config"],
                                       f"{source} (agent config)", saved=True)
        return config, algo_config, scenario_from_dict(saved["scenario"], source=f"{source} (checkpoint)")

    @classmethod
    def from_checkpoint(cls, saved, source, device="cpu", configs=None):
        """`build`, then the checkpoint's networks, optimiser and normaliser statistics loaded;
        `configs` (from `configs`, possibly changed) default to the checkpoint's own."""
        config, algo_config, scenario = configs or cls.configs(saved, source)
        predictor = None
        if saved["predictor"] is not None:
            from .predictor import (
                EvePredictor,  # torch's LSTM only for runs that have one
            )

            predictor = EvePredictor.from_config(saved["predictor"]["config"])  # its weights: `restore`
        model = cls.build(scenario, config, algo_config, predictor, device)
        model.restore(saved, source)
        return model

    def restore(self, saved, source="checkpoint"):
        """Load a checkpoint's networks, optimiser, normaliser statistics and predictor weights
        into this model (built for the same configs), each checked first (`check_loaded`): a
        forged or damaged one is refused (`BadFile` naming `source` and the tensor) before anything
        is loaded."""
        self.check_loaded(saved, source)
        self.agent.load_checkpoint_state(saved["agent"])
        for key, normaliser in self.normalisers.items():
            normaliser.load_state_dict(saved["normalisers"][key])
        if self.predictor is not None:
            self.predictor.load_state_dict(saved["predictor"]["state_dict"])
        self.saved = saved

    def check_loaded(self, saved, source="checkpoint"):
        """Refuse (`BadFile`) a checkpoint's states that do not fit the networks they fill: every
        tensor of the networks, the optimiser and the predictor of the shape and dtype of the one
        it replaces and finite; every normaliser's statistics as `RunningNormaliser.state_problem`
        asks.  A file whose checksum was recomputed after a change passes `marjam.files`' check,
        and would otherwise fail mid-evaluation (a shape) or quietly give NaN actions."""
        agent = saved.get("agent") if isinstance(saved.get("agent"), dict) else {}
        check_state_dict(agent.get("networks"), self.agent.state_dict(), source, "agent.networks")
        check_optimizer_state(agent.get("optimizer"), self.agent.optimizer, source, "agent.optimizer")
        normalisers = saved.get("normalisers")
        if not isinstance(normalisers, dict) or set(normalisers) != set(self.normalisers):
            raise BadFile(f"{source}: normalisers: expected the inputs {', '.join(sorted(self.normalisers))}, got "
                          f"{', '.join(sorted(map(str, normalisers))) if isinstance(normalisers, dict) else normalisers!r}")
        for key, normaliser in self.normalisers.items():
            problem = normaliser.state_problem(normalisers[key])
            if problem:
                raise BadFile(f"{source}: normalisers.{key}: {problem}")
        if self.predictor is not None:
            check_state_dict((saved["predictor"] or {}).get("state_dict"), self.predictor.state_dict(), source,
                             "predictor.state_dict")

    def checkpoint(self):
        """The model's part of a checkpoint (the trainer adds its step count and progress)."""
        predictor = None
        if self.predictor is not None:
            predictor = {"config": self.predictor.config(), "state_dict": self.predictor.state_dict()}
        return {"train_config": asdict(self.config), "agent": self.agent.checkpoint_state(),
                "normalisers": {k: n.state_dict() for k, n in self.normalisers.items()}, "predictor": predictor,
                "scenario": self.scenario.to_dict(), "scenario_name": self.scenario.name}

    def inputs(self, scenario=None):
        """The network inputs for `scenario` (default: the training scenario); it must have the
        same agents and Eves as the training scenario."""
        scenario = scenario or self.scenario
        if scenario.jamming != self.scenario.jamming:
            raise ValueError(f"the checkpoint was trained with jamming {'on' if self.scenario.jamming else 'off'}: "
                             f"it cannot drive {scenario.name} with jamming {'on' if scenario.jamming else 'off'} "
                             "(its actors are those of the UAVs it was trained with; train with the same "
                             "--no-jamming setting)")
        inputs = build_inputs(scenario, self.predictor, self.config.budget_share)
        if inputs.dims != {k: n.mean.shape[0] for k, n in self.normalisers.items()}:
            raise ValueError(f"{scenario.name}: its agents, Eves or history length differ "
                             f"from those the checkpoint was trained on ({self.scenario.name})")
        return inputs


def check_state_dict(saved, expected, source, where):
    """Refuse (`BadFile`, naming `source` and ``where.<tensor>``) a state dict read from a file
    unless it holds exactly `expected`'s tensors (a module's ``state_dict()``), each of the same
    shape and dtype, and finite: what ``load_state_dict`` would take, checked before it does."""
    if not isinstance(saved, dict):
        raise BadFile(f"{source}: {where}: expected a mapping of tensors, got {type(saved).__name__}")
    missing, unknown = [k for k in expected if k not in saved], [k for k in saved if k not in expected]
    if missing or unknown:
        raise BadFile(f"{source}: {where}: " + "; ".join(filter(None, (
            missing and f"missing {', '.join(missing[:5])}", unknown and f"unexpected {', '.join(map(str, unknown[:5]))}")))
            + " (not the networks this checkpoint's configs build)")
    for name, want in expected.items():
        if isinstance(want, torch.Tensor):
            check_tensor(saved[name], tuple(want.shape), want.dtype, source, f"{where}.{name}")
        elif not _same_plain(saved[name], want):  # a TensorDict's batch size and device, say
            raise BadFile(f"{source}: {where}.{name}: {shown(saved[name])}, the network has {shown(want)}")


def _same_plain(saved, want):
    """Whether a plain entry of a state dict read back (a list where a tuple was written) is `want`."""
    if isinstance(want, (tuple, list)):
        return isinstance(saved, (tuple, list)) and list(saved) == list(want)
    return saved == want and type(saved) is type(want)


def check_tensor(value, shape, dtype, source, where):
    """Refuse (`BadFile`) `value` unless it is a finite tensor of `shape` (None: any) and `dtype`."""
    if not isinstance(value, torch.Tensor):
        raise BadFile(f"{source}: {where}: expected a tensor, got {type(value).__name__}")
    if (shape is not None and tuple(value.shape) != shape) or value.dtype != dtype:
        raise BadFile(f"{source}: {where}: shape {tuple(value.shape)}, dtype {value.dtype}; the network expects "
                      f"shape {shape}, dtype {dtype} (a forged or mismatched file)")
    if value.is_floating_point() and not bool(torch.isfinite(value).all()):
        raise BadFile(f"{source}: {where}: holds NaN or infinite values (a forged or damaged file)")


def check_optimizer_state(saved, optimizer, source, where):
    """Refuse (`BadFile`) an optimiser state whose per-parameter tensors (Adam's moments) do not
    fit the parameters they belong to, or are not finite; its layout (the groups) is what the
    optimiser's own ``load_state_dict`` checks."""
    if not isinstance(saved, dict) or not isinstance(saved.get("state"), dict):
        raise BadFile(f"{source}: {where}: expected an optimiser state (a mapping with 'state')")
    params = [p for group in optimizer.param_groups for p in group["params"]]
    for index, entry in saved["state"].items():
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(params) \
                or not isinstance(entry, dict):
            raise BadFile(f"{source}: {where}.state.{index}: not one of the optimiser's {len(params)} parameters")
        for key, value in entry.items():
            if isinstance(value, torch.Tensor):
                shape = () if key == "step" else tuple(params[index].shape)
                check_tensor(value, shape, value.dtype if key == "step" else params[index].dtype, source,
                             f"{where}.state.{index}.{key}")


def load_trained(path, device="cpu"):
    """A `Trained` rebuilt from a checkpoint file or run folder, in evaluation mode; a run folder
    gives the policy the run ended with (its ``best.pt`` where it has one, `TrainConfig.final_policy`)."""
    model = Trained.from_checkpoint(load_training_checkpoint(path, device, policy=True),
                                    checkpoint_path(path, policy=True), device)
    model.agent.eval()
    return model


class LearnedPolicy(Policy):
    """A trained agent as a batch policy for `marjam.evaluation.evaluate` (centralised inputs)."""

    def __init__(self, agent, inputs, normalisers, deterministic=True, name="learned", decoder_only=False):
        if decoder_only and not hasattr(agent, "cvae"):
            raise ValueError(f"decoder_only needs a SAC-CVAE agent, whose CVAE decodes; got {type(agent).__name__}")
        self.agent, self.inputs, self.normalisers = agent, inputs, normalisers
        self.deterministic, self.decoder_only = deterministic, decoder_only
        """`decoder_only`: SAC-CVAE with its actor switched off (`SACCVAE._actors`)."""
        self.name = name

    def act(self, obs_alice, obs_bobs, state):
        raw = self.inputs.batch(obs_alice, obs_bobs, state)
        options = {"decoder_only": True} if self.decoder_only else {}
        action = self.agent.act(normalise(self.normalisers, raw, self.agent.device), self.deterministic, **options)
        return action.cpu().numpy().astype(np.float64).reshape(len(obs_alice), -1, 4)

    @property
    def estimator(self):
        """The LSTM's `EveEstimateTransform` the inputs go through (None without a predictor):
        `marjam.evaluation.evaluate` records its estimates as each Eve's."""
        return self.inputs.transform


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
