"""The views of the team for other libraries: one gymnasium agent, and SuperSuit's parameter sharing."""

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import PPO
from torch.nn.utils import parameters_to_vector

import marjam
from marjam.evaluation import evaluate
from marjam.policies import HoverPolicy
from marjam.wrappers import JointActionPolicy, JointGymEnv, parameter_sharing_vec_env


@pytest.mark.parametrize("scenario", ["approach", "extended"])
def test_the_joint_env_passes_gymnasiums_checker(scenario):
    check_env(JointGymEnv(scenario, seed=0), skip_render_check=True)


def test_the_joint_env_is_the_parallel_env_seen_whole():
    joint = JointGymEnv("extended")
    parallel = marjam.parallel_env("extended")
    state, _ = joint.reset(seed=4)
    parallel.reset(seed=4)
    np.testing.assert_array_equal(state, parallel.state())
    rng = np.random.default_rng(0)
    truncated, steps = False, 0
    while not truncated:
        action = rng.uniform(-1, 1, 16).astype(np.float32)
        state, reward, terminated, truncated, info = joint.step(action)
        _, rewards, _, truncations, _ = parallel.step(dict(zip(parallel.possible_agents, action.reshape(4, 4))))
        assert reward == rewards["alice"] and not terminated and truncated == truncations["alice"]
        np.testing.assert_array_equal(state, parallel.state())
        steps += 1
    assert steps == 100 and info["slot"] == 100
    state, _ = joint.reset()  # no seed: the next episode, as the parallel env's own reset gives it
    parallel.reset()
    np.testing.assert_array_equal(state, parallel.state())


def test_the_joint_env_takes_the_constructors_seed_as_the_parallel_env_does():
    joint, parallel = JointGymEnv("approach", seed=3), marjam.parallel_env("approach", seed=3)
    state, info = joint.reset()
    _, infos = parallel.reset()
    np.testing.assert_array_equal(state, parallel.state())
    assert info.keys() == {"positions"}
    for name, position in infos["alice"]["positions"].items():
        np.testing.assert_array_equal(info["positions"][name], position)


def test_a_joint_action_policy_is_evaluated_like_the_policy_it_mirrors():
    hover = HoverPolicy("approach")
    seen = []

    def hover_joint(states):
        seen.append(states.shape)
        return np.tile([0.0, 0.0, 0.0, hover.power_action], (len(states), 2))  # [B, 4 U], U = 2

    joint = evaluate("approach", JointActionPolicy(hover_joint, name="hover"), episodes=2, progress=False)
    assert joint == evaluate("approach", hover, episodes=2, progress=False)
    assert seen[0] == (2, marjam.parallel_env("approach").state_space.shape[0])  # global states, one per episode


def test_ppo_trains_one_policy_shared_by_every_agent_on_the_supersuit_vector_env():
    vec = parameter_sharing_vec_env("approach", copies=2)
    parallel = marjam.parallel_env("approach")
    sizes = [parallel.observation_space(agent).shape[0] for agent in parallel.possible_agents]
    assert sizes == [56, 57]  # alice, bob_0
    assert vec.num_envs == 2 * 2 and vec.observation_space.shape == (57,)

    model = PPO("MlpPolicy", vec, n_steps=16, batch_size=32, n_epochs=1, seed=7)
    first = model.env.reset()
    for copy in range(2):  # SB3's seed reaches the copies: copy c starts as reset(seed=7 + c)
        observations, _ = parallel.reset(seed=7 + copy)
        np.testing.assert_array_equal(first[2 * copy], np.append(observations["alice"], 0.0))  # zero-padded
        np.testing.assert_array_equal(first[2 * copy + 1], observations["bob_0"])
    model.learn(total_timesteps=64)
    assert model.num_timesteps == 64  # 16 steps of 4 rows


def test_two_ppo_runs_with_the_same_seed_are_the_same_run():
    def run(seed):
        model = PPO("MlpPolicy", parameter_sharing_vec_env("approach", copies=2), n_steps=16, batch_size=32,
                    n_epochs=1, seed=seed)
        model.learn(total_timesteps=64)
        return model.rollout_buffer.actions.copy(), parameters_to_vector(model.policy.parameters()).detach()

    actions, parameters = run(0)
    again_actions, again_parameters = run(0)
    np.testing.assert_array_equal(actions, again_actions)
    assert torch.equal(parameters, again_parameters)
    other_actions, _ = run(1)
    assert not np.array_equal(actions, other_actions)


def test_the_agent_indicator_follows_the_padding_and_unseeded_copies_differ():
    vec = parameter_sharing_vec_env("approach", copies=2, agent_indicator=True)
    assert vec.observation_space.shape == (57 + 2,)
    rows = vec.reset()
    top = vec.observation_space.high.max()  # SuperSuit's indicator value
    for copy in range(2):
        alice, bob = rows[2 * copy], rows[2 * copy + 1]
        assert alice[56] == 0.0 and list(alice[57:]) == [top, 0.0]
        assert list(bob[57:]) == [0.0, top]
    assert not np.array_equal(rows[0], rows[2])  # each copy has its own seed, none given
