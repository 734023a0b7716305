"""The networks TorchRL's learners here build on marjam's groups: per-group actors, the critics' heads."""

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import NormalParamExtractor
from torch import nn
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal

from .env import MarjamTorchEnv

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
"""A config's ``activation`` names one of these."""


def build_actor(env, config, device):
    """The groups' actors as one module: ``(group, "observation")`` in, ``(group, "action")`` and
    ``(group, "action_log_prob")`` out.  Per group a `MultiAgentMLP` on each agent's own
    observation (decentralised; `config.share_params`: one network for the group's agents) gives
    the mean and scale of a `TanhNormal` on [-1, 1]^4, as in TorchRL's multi-agent tutorials.
    Returns (the sequence of every group's actor, {group: its `ProbabilisticActor`})."""
    actors = {}
    for group, agents in env.group_map.items():
        net = nn.Sequential(
            MultiAgentMLP(n_agent_inputs=env.observation_spec[group, "observation"].shape[-1],
                          n_agent_outputs=2 * env.action_spec[group, "action"].shape[-1], n_agents=len(agents),
                          centralised=False, share_params=config.share_params, device=device,
                          depth=len(config.hidden), num_cells=list(config.hidden),
                          activation_class=ACTIVATIONS[config.activation]),
            NormalParamExtractor())  # [loc, scale], the scale made positive
        module = TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "loc"), (group, "scale")])
        actors[group] = ProbabilisticActor(
            module, spec=env.full_action_spec_unbatched[group, "action"], in_keys=[(group, "loc"), (group, "scale")],
            out_keys=[(group, "action")], distribution_class=TanhNormal,
            distribution_kwargs={"low": -1.0, "high": 1.0}, return_log_prob=True)
    return TensorDictSequential(*actors.values()), actors


class GroupValue(nn.Module):
    """A centralised critic's one value, given to each of a group's n agents: [..., 1] -> [..., n, 1].

    `critic` maps its inputs (the global state; for a Q-function also the group's actions,
    flattened over its agents) to one value: every agent earns the team reward, so every agent of
    the group has the same value, and TorchRL's losses read it at the reward's shape [n, 1]."""

    def __init__(self, critic, n_agents):
        super().__init__()
        self.critic, self.n_agents = critic, n_agents

    def forward(self, state, *actions):
        inputs = torch.cat([state, *(a.flatten(-2) for a in actions)], dim=-1) if actions else state
        value = self.critic(inputs).unsqueeze(-2)
        return value.expand(*value.shape[:-2], self.n_agents, 1)


def untrained_actor(scenario, config, device="cpu"):
    """The untrained actor module `build_actor` makes for `scenario` under `config` (a MAPPO or
    MASAC config): what a trained run's weights are loaded into."""
    env = MarjamTorchEnv(scenario, num_envs=1, seed=0, device=device)
    return build_actor(env, config, device)[0]
