"""marjam as a TorchRL environment (`marjam.torchrl.MarjamTorchEnv`): specs, groups, seeding, resets."""

import dataclasses

import numpy as np
import pytest

pytest.importorskip("torchrl")

import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

import marjam
from marjam.sim.simulator import BatchedSimulator
from marjam.torchrl import MarjamTorchEnv

SHIPPED = marjam.shipped_scenarios()


def short(name="approach", slots=3, **changes):
    """A shipped scenario cut to `slots` slots, so that a test crosses episode ends cheaply."""
    s = marjam.load_scenario(name)
    return dataclasses.replace(s, time=dataclasses.replace(s.time, slots=slots), **changes)


def joint_actions(env, rng):
    """Random actions for every group, as a tensordict, and the same as the simulator's [B, U, 4]."""
    B = env.num_envs
    groups = {g: torch.tensor(rng.uniform(-1, 1, (B, len(a), 4)), dtype=torch.float32)
              for g, a in env.group_map.items()}
    td = TensorDict({g: TensorDict({"action": a}, batch_size=(B, a.shape[1])) for g, a in groups.items()},
                    batch_size=(B,))
    return td, torch.cat(list(groups.values()), dim=1).double().numpy()


@pytest.mark.parametrize("name", SHIPPED)
def test_check_env_specs_passes(name):
    env = MarjamTorchEnv(name, num_envs=4, seed=0)
    check_env_specs(env, break_when_any_done="both")
    check_env_specs(env, seed=7)


def test_check_env_specs_passes_without_jamming():
    env = MarjamTorchEnv(marjam.load_scenario("approach").changed(jamming=False), num_envs=2, seed=0)
    assert env.group_map == {"alice": ["alice"]}
    check_env_specs(env)


def test_agents_are_grouped_by_role_alice_and_the_jammers():
    env = MarjamTorchEnv("extended", num_envs=2, seed=0)
    assert env.group_map == {"alice": ["alice"], "jammers": ["bob_0", "bob_1", "bob_2"]}
    obs = env.observation_spec
    d_alice, d_bob = len(env.simulator.observation_layouts["alice"]), len(env.simulator.observation_layouts["bob_0"])
    assert d_bob == d_alice + 1  # why two groups: the shapes differ
    assert obs["alice", "observation"].shape == (2, 1, d_alice)
    assert obs["jammers", "observation"].shape == (2, 3, d_bob)
    assert obs["state"].shape == (2, len(env.simulator.state_layout))
    assert env.action_spec["jammers", "action"].shape == (2, 3, 4)
    assert set(env.reward_keys) == {("alice", "reward"), ("jammers", "reward")}


def test_observations_and_rewards_equal_the_simulators_for_the_same_seed_and_actions_across_episodes():
    scenario = short("extended", slots=3)
    env = MarjamTorchEnv(scenario, num_envs=3, seed=5)
    sim = BatchedSimulator(scenario, num_envs=3, seed=5)  # the simulator's own auto-reset
    rng = np.random.default_rng(0)
    td = env.reset()
    obs_alice, _, _ = sim.reset()
    np.testing.assert_array_equal(td["alice", "observation"][:, 0].numpy(), obs_alice)
    rewards = []
    for step in range(8):  # episodes of 3 slots: two ends and resets on the way
        actions, joint = joint_actions(env, rng)
        td.update(actions)
        stepped, td = env.step_and_maybe_reset(td)
        result = sim.step(joint)
        nxt = stepped["next"]
        ended = result.truncated
        assert nxt["done"].squeeze(-1).tolist() == ended.tolist() == [step % 3 == 2] * 3
        assert nxt["truncated"].squeeze(-1).tolist() == ended.tolist()
        assert not nxt["terminated"].any() and not nxt["jammers", "terminated"].any()
        assert nxt["jammers", "done"].squeeze(-1).tolist() == [[e] * 3 for e in ended]
        # after the step: the slot's own observations (the final ones where an episode ended)
        final_alice = np.where(ended[:, None], result.final_obs_alice, result.obs_alice)
        final_bobs = np.where(ended[:, None, None], result.final_obs_bobs, result.obs_bobs)
        np.testing.assert_array_equal(nxt["alice", "observation"][:, 0].numpy(), final_alice)
        np.testing.assert_array_equal(nxt["jammers", "observation"].numpy(), final_bobs)
        np.testing.assert_array_equal(nxt["state"].numpy(), np.where(ended[:, None], result.final_state, result.state))
        for group, n in (("alice", 1), ("jammers", 3)):  # the team reward, per agent
            np.testing.assert_array_equal(nxt[group, "reward"].numpy(),
                                          np.repeat(result.reward.astype(np.float32)[:, None, None], n, axis=1))
        # and the next step starts from the new episode's observations, as the simulator's
        np.testing.assert_array_equal(td["alice", "observation"][:, 0].numpy(), result.obs_alice)
        np.testing.assert_array_equal(td["jammers", "observation"].numpy(), result.obs_bobs)
        np.testing.assert_array_equal(td["state"].numpy(), result.state)
        rewards.append(result.reward.copy())
    assert len({tuple(r) for r in rewards}) == 8  # the episodes differ: each copy's generator carried on


def test_copy_i_plays_the_episode_of_a_single_environment_seeded_seed_plus_i():
    env = MarjamTorchEnv("approach", num_envs=3, seed=40)
    single = marjam.parallel_env("approach")
    td = env.reset()
    obs, _ = single.reset(seed=42)
    np.testing.assert_array_equal(td["alice", "observation"][2, 0].numpy(), obs["alice"])
    np.testing.assert_array_equal(td["jammers", "observation"][2, 0].numpy(), obs["bob_0"])
    np.testing.assert_array_equal(td["state"][2].numpy(), single.state())


def test_set_seed_reseeds_every_copy_from_the_next_reset():
    env = MarjamTorchEnv("approach", num_envs=2, seed=0)
    env.set_seed(11)
    td = env.reset()
    sim = BatchedSimulator("approach", num_envs=2, seed=11)
    np.testing.assert_array_equal(td["state"].numpy(), sim.reset()[2])


def test_a_partial_reset_restarts_only_the_masked_copies_from_their_own_generators():
    env = MarjamTorchEnv("approach", num_envs=3, seed=0)
    sim = BatchedSimulator("approach", num_envs=3, seed=0, autoreset=False)
    rng = np.random.default_rng(1)
    td = env.reset()
    sim.reset()
    actions, joint = joint_actions(env, rng)
    td.update(actions)
    td = step_mdp(env.step(td))
    sim.step(joint)
    mask = torch.tensor([[False], [True], [False]])
    td.set("_reset", mask)
    out = env.reset(td)
    sim.reset_envs(mask.squeeze(-1).numpy())
    np.testing.assert_array_equal(out["state"].numpy(), sim.state)
    assert out["state"][:, 0].tolist() == [pytest.approx(1 / 100), 0.0, pytest.approx(1 / 100)]  # slot_frac


def test_observations_stay_inside_their_specs():
    env = MarjamTorchEnv("extended", num_envs=2, seed=0)
    rollout = env.rollout(20)
    for key in (("alice", "observation"), ("jammers", "observation"), ("state",)):
        for t in range(20):
            assert env.observation_spec[key].is_in(rollout.get(("next", *key))[:, t]), (key, t)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_tensors_live_on_the_device_asked_for():
    env = MarjamTorchEnv("approach", num_envs=2, seed=0, device="cuda")
    check_env_specs(env)
    td = env.rollout(3)
    assert td["alice", "observation"].device.type == "cuda" and td["next", "state"].device.type == "cuda"
