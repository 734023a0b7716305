"""The levers for coordinating many jammers: the shared-jammers actor layout, layer-normalised critics and
a heuristic warm-up."""

import numpy as np
import pytest
import torch

import marjam
from marjam.errors import InvalidConfig
from marjam.learning.actors import actor_specs
from marjam.learning.learners import WARMUP_NOISE
from marjam.learning.algorithms import ALGORITHMS, algorithm
from marjam.learning.sac import SAC, SACConfig
from marjam.learning.trained import DecentralisedPolicy, load_trained
from marjam.learning.trainer import LearnedPolicy, TrainConfig, Trainer
from marjam.policies import HeuristicPolicy
from marjam.validation import identity_dict

AGENTS = ["alice", "bob_0", "bob_1", "bob_2"]
DIMS = {"state": 9, "alice": 6, "bob_0": 7, "bob_1": 7, "bob_2": 7}


def shared_sac(**changes):
    torch.manual_seed(0)
    return SAC(DIMS["state"], actor_specs("shared-jammers", DIMS, AGENTS), SACConfig(hidden=(16, 16), **changes))


def test_the_jammers_share_one_network_and_tell_themselves_apart_by_their_index():
    agent = shared_sac()
    per_agent = SAC(DIMS["state"], actor_specs("per-agent", DIMS, AGENTS), SACConfig(hidden=(16, 16)))
    assert agent.n_networks == 2 and agent.members == (0, 1, 1, 1)
    first = agent.actor.net[0]
    assert first.weight.shape[0] == 2 and per_agent.actor.net[0].weight.shape[0] == 4
    # the widest observation (7) and the 3-entry one-hot after it
    assert agent.input_width == 10
    same = torch.randn(5, 7)
    inputs = {"alice": torch.randn(5, 6), "bob_0": same, "bob_1": same, "bob_2": same}
    actions = agent.act(inputs, deterministic=True).reshape(5, 4, 4)
    assert not torch.allclose(actions[:, 1], actions[:, 2]) and not torch.allclose(actions[:, 2], actions[:, 3])
    for i, spec in enumerate(agent.actor_specs):  # decentralised: each from its own input alone
        torch.testing.assert_close(agent.single_actor_action(spec, inputs[spec.name]), actions[:, i])


def test_a_loss_on_one_jammers_action_moves_the_jammers_network_only():
    agent = shared_sac()
    inputs = {"alice": torch.randn(5, 6), **{b: torch.randn(5, 7) for b in AGENTS[1:]}}
    action, _ = agent.policy(inputs, deterministic=True)
    action[:, 12:].sum().backward()  # bob_2's action
    grad = agent.actor.net[0].weight.grad
    assert grad[0].abs().sum() == 0 and grad[1].abs().sum() > 0


@pytest.mark.slow
@pytest.mark.parametrize("algo", list(ALGORITHMS))
def test_a_tiny_run_with_shared_jammers_trains_saves_and_acts_decentralised(algo, tmp_path):
    trainer = Trainer("extended", TrainConfig(algo=algo, actor="shared-jammers", steps=96, envs=4, learning_starts=48,
                                              eval_every=96, eval_episodes=2, predictor=False),
                      algo_config=algorithm(algo).config(**({"rollout_steps": 48, "batch_size": 16}
                                                            if algo == "ppo" else {})),
                      out=tmp_path, progress=False)
    trainer.train()
    assert trainer.agent.updates > 0 and trainer.agent.members == (0, 1, 1, 1)
    sim = marjam.BatchedSimulator("extended", 3, seed=5)
    obs = sim.reset()
    trained = load_trained(tmp_path)
    np.testing.assert_allclose(LearnedPolicy(trained.agent, trained.inputs(), trained.normalisers).act(*obs),
                               trainer.policy().act(*obs), rtol=1e-6, atol=1e-7)
    env = marjam.parallel_env("extended", seed=0)
    observations, _ = env.reset(seed=0)
    actions = DecentralisedPolicy.load(tmp_path).act_all(observations)
    assert set(actions) == set(AGENTS) and all(np.all(np.abs(a) <= 1) for a in actions.values())


def test_layer_normalised_critics_do_not_see_the_scale_of_their_first_layer():
    state, action = torch.randn(8, 9), torch.rand(8, 16) * 2 - 1
    for layer_norm in (False, True):
        agent = shared_sac(critic_layer_norm=layer_norm)
        before = (agent.q(state, action), agent.value(state))
        with torch.no_grad():  # a positive scale of a layer's pre-activations is what a norm removes
            for first in (agent.q.net[0], agent.value[0]):
                first.weight.mul_(3.0)
                first.bias.mul_(3.0)
        after = (agent.q(state, action), agent.value(state))
        same = all(torch.allclose(b, a, atol=1e-4) for b, a in zip(before, after))
        assert same == layer_norm


def test_critics_without_layer_norm_keep_the_run_identity_they_had():
    assert "critic_layer_norm" not in identity_dict(SACConfig())
    assert identity_dict(SACConfig(critic_layer_norm=True))["critic_layer_norm"] is True


def test_a_heuristic_warm_up_fills_the_replay_with_the_heuristics_actions_perturbed(tmp_path):
    config = TrainConfig(algo="sac", warmup="heuristic", steps=64, envs=4, learning_starts=64, eval_every=64,
                         eval_episodes=1, predictor=False)
    trainer = Trainer("extended", config, algo_config=algorithm("sac").config(hidden=(16, 16)), out=tmp_path,
                      progress=False)
    heuristic = HeuristicPolicy(trainer.scenario)
    demonstrated, taken = [], []
    original = trainer.learner.explore

    def spy(raw, env_steps, demonstration=None):
        demonstrated.append(heuristic.act(trainer.sim.obs_alice, trainer.sim.obs_bobs, trainer.sim.state))
        taken.append(original(raw, env_steps, demonstration))
        return taken[-1]

    trainer.learner.explore = spy
    trainer.train()
    offset = np.concatenate(taken) - np.concatenate(demonstrated).reshape(len(np.concatenate(taken)), -1)
    inside = np.abs(np.concatenate(taken)) < 1  # clipping at the box edge shortens the noise
    assert abs(offset[inside].std() - WARMUP_NOISE) < 0.05 and abs(offset[inside].mean()) < 0.05
    np.testing.assert_array_equal(trainer.learner.buffer.action[:64].numpy(), np.concatenate(taken).astype(np.float32))


def test_a_warm_up_is_refused_for_ppo():
    with pytest.raises(InvalidConfig, match="warmup.*own rollouts"):
        Trainer("approach", TrainConfig(algo="ppo", warmup="heuristic", steps=64), progress=False)
