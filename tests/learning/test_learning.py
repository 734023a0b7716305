"""The learning algorithms: training runs, one update's effect, the CVAE, PPO's advantages,
checkpoints, decentralised execution."""

import dataclasses
import json

import numpy as np
import pytest
import torch

import marjam
from marjam.errors import InvalidConfig
from marjam.learning.actors import per_agent_specs
from marjam.learning.algorithms import ALGORITHMS, algorithm, config_from_dict
from marjam.learning.checkpoint import load_checkpoint, save_checkpoint
from marjam.learning.ddpg import DDPG, TD3
from marjam.learning.networks import CVAE
from marjam.learning.ppo import PPO, PPOConfig, generalised_advantages
from marjam.learning.sac import SAC, SACCVAE, SACConfig, SACCVAEConfig
from marjam.learning.trained import DecentralisedPolicy, load_trained
from marjam.learning.trainer import LearnedPolicy, TrainConfig, Trainer
from marjam.runs.settings import PRESETS
from marjam.validation import identity_dict, setting

TINY = dict(steps=96, envs=4, learning_starts=48, eval_every=96, eval_episodes=2, predictor=False,
            updates_per_step=1.0)  # one update per env step: the counts below
TINY_PPO = dict(rollout_steps=48, batch_size=16, epochs=2)  # 2 rollouts of 12 slots x 4 copies, 3 minibatches each


def tiny_config(algo):
    return algorithm(algo).config(**(TINY_PPO if algo == "ppo" else {}))


def finite(stats):
    return all(np.isfinite(v) for v in stats.values())


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["approach", "extended"])
@pytest.mark.parametrize("algo", list(ALGORITHMS))
@pytest.mark.parametrize("actor", ["per-agent", "joint"])
def test_a_tiny_budget_trains_without_error_and_losses_stay_finite(scenario, algo, actor, tmp_path):
    trainer = Trainer(scenario, TrainConfig(algo=algo, actor=actor, **TINY), algo_config=tiny_config(algo),
                      out=tmp_path)
    result = trainer.train()
    assert trainer.env_steps == 96
    # off-policy: one update per env step after the 48 warm-up steps; PPO: 2 rollouts x 2 epochs x 3 minibatches
    assert trainer.agent.updates == (12 if algo == "ppo" else 48)
    assert np.isfinite(result["metrics"]["total_reward"]["mean"])
    train_stats = json.loads((tmp_path / "metrics.jsonl").read_text().splitlines()[-1])["train"]
    losses = {k: v for k, v in train_stats.items() if k.endswith("loss")}
    assert losses and finite(losses)
    if algo == "sac-cvae":  # the trainer tells the agent the updates it plans; K (475) is not reached
        assert trainer.agent.planned_updates == 48 and "cvae_loss" in losses
    assert (tmp_path / "checkpoint.pt").is_file()
    assert load_trained(tmp_path).agent.config == trainer.algo_config


def test_without_jamming_alice_alone_is_trained_and_no_jammer_transmits_or_spends_energy():
    scenario = dataclasses.replace(marjam.load_scenario("approach"), jamming=False)
    trainer = Trainer(scenario, TrainConfig(algo="sac", **TINY), progress=False)
    trainer.train()
    assert [spec.name for spec in trainer.agent.actor_specs] == ["alice"] and trainer.agent.action_dim == 4
    policy, sim = trainer.policy(), marjam.BatchedSimulator(scenario, 2, seed=1000, autoreset=False)
    obs, energy = sim.reset(), 0.0
    for _ in range(sim.slots):
        sim.step(policy.act(*obs))
        obs = sim.obs_alice, sim.obs_bobs, sim.state
        assert sim.uav_power.shape == sim.energy_j.shape == (2, 1)  # Alice's column only
        assert np.all(sim.interference_w == 0.0)
        energy += sim.energy_j[:, 0]
    result = trainer.evaluate(episodes=2, seed=1000)
    np.testing.assert_allclose([row["total_energy_j"] for row in result["per_episode"]], energy, rtol=1e-9)


@pytest.mark.parametrize("predictor", [False, True])
def test_the_replay_buffer_holds_each_transitions_own_start_and_next_state(predictor):
    # regression: without the predictor the inputs were views of the simulator's buffers, so the
    # next step overwrote a transition's start with its next state before it was stored
    config = TrainConfig(algo="sac", steps=40, envs=2, learning_starts=40, eval_every=40, eval_episodes=1,
                         predictor=predictor, predictor_episodes=2, predictor_epochs=1)
    trainer = Trainer("approach", config, progress=False)
    trainer.train()
    buffer = trainer.learner.buffer
    now, after = buffer.now["state"][:40], buffer.next["state"][:40]
    assert not torch.equal(now, after)
    torch.testing.assert_close(after[:-2], now[2:])  # row t's next state is row t + B's start (B = 2)
    sim = marjam.BatchedSimulator("approach", 2, seed=0)
    first = trainer.inputs.batch(*sim.reset())["state"]
    torch.testing.assert_close(now[:2], torch.as_tensor(first))  # the first stored starts are the resets


@pytest.mark.slow
def test_the_lstm_predictor_shrinks_the_inputs_and_trains_along(tmp_path):
    config = TrainConfig(algo="sac-cvae", predictor=True, predictor_episodes=4, predictor_epochs=2,
                         predictor_finetune_every=48, **{k: v for k, v in TINY.items() if k != "predictor"})
    trainer = Trainer("extended", config, out=tmp_path)
    raw = trainer.inputs.names["state"]
    assert "eve_2.est.x_m" in raw and not any(".hist[" in name for name in raw)
    full = marjam.parallel_env("extended").state_space.shape[0]
    assert trainer.inputs.dims["state"] == full - 3 * 10 * 4 + 3 * 4
    trainer.train()
    assert trainer.env_steps == 96


def small_agent(cls, **changes):
    config = cls.config_class(hidden=(32, 32), cvae_hidden=(32, 32), **changes)
    return cls(6, per_agent_specs({"alice": 5, "bob_0": 4}), config)


def random_batch(n=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"state": torch.randn(n, 6, generator=g), "next_state": torch.randn(n, 6, generator=g),
            "alice": torch.randn(n, 5, generator=g), "bob_0": torch.randn(n, 4, generator=g),
            "next_alice": torch.randn(n, 5, generator=g), "next_bob_0": torch.randn(n, 4, generator=g),
            "action": torch.rand(n, 8, generator=g) * 2 - 1, "reward": torch.randn(n, generator=g),
            "done": torch.zeros(n)}


def parameters(module):
    return [p.detach().clone() for p in module.parameters()]


def changed(before, module):
    return all(not torch.equal(b, p) for b, p in zip(before, module.parameters()))


@pytest.mark.parametrize("cls", [SACCVAE, SAC])
def test_one_update_changes_every_learner_and_moves_the_target_by_its_soft_update(cls):
    agent = small_agent(cls)
    learners = ("value", "q", "actor") + (("cvae",) if cls is SACCVAE else ())
    before = {name: parameters(getattr(agent, name)) for name in learners}
    target_before = parameters(agent.value_target)
    alpha_before = agent.log_alpha.item()
    agent.update(random_batch())
    for name in learners:
        assert changed(before[name], getattr(agent, name)), name
    assert agent.log_alpha.item() != alpha_before
    tau = agent.config.tau
    for old, new_value, target in zip(target_before, agent.value.parameters(), agent.value_target.parameters()):
        torch.testing.assert_close(target, old + tau * (new_value.detach() - old))


def test_sac_cvae_reports_the_batchs_mean_advantage_condition_and_its_regulariser():
    agent, batch = small_agent(SACCVAE, zeta_value="policy"), random_batch()  # the paper's zeta, on the soft V
    with torch.no_grad():  # zeta = tanh(min Q(s, a) - V(s)) (Eq. 26) before the update moves the critics
        zeta = torch.tanh(agent.q(batch["state"], batch["action"]).min(0).values - agent.value(batch["state"]).squeeze(-1))
    stats = agent.update(batch)
    assert stats["zeta"] == pytest.approx(zeta.mean().item(), rel=1e-5)
    assert stats["regulariser"] > 0
    assert "zeta" not in small_agent(SAC).update(batch)


def test_the_cvae_is_frozen_after_its_first_k_updates():
    agent = small_agent(SACCVAE, cvae_updates=1)
    agent.update(random_batch(seed=1))
    frozen = parameters(agent.cvae)
    agent.update(random_batch(seed=2))
    assert all(torch.equal(b, p) for b, p in zip(frozen, agent.cvae.parameters()))


ADDED_SINCE = {"alpha_lr": None, "alpha_min": 0.0, "regulariser": "sum", "lambda_without_bonus": False,
               "q_normalised": True, "cvae_fraction": None,
               "zeta_value": "policy", "residual": 0.0,
               "residual_space": "action"}  # SAC-CVAE's fields since 27b71ef, at what a config saved before them meant


def test_the_sac_configs_keep_the_dict_run_identities_hash_and_use_cvae_fixed_by_the_class():
    # asdict(config) is hashed into run identities: SAC's keeps SAC-CVAE's fields, both keep use_cvae first
    sac, sac_cvae = (dataclasses.asdict(algorithm(name).config()) for name in ("sac", "sac-cvae"))
    assert list(sac) == [
        "use_cvae", "batch_size", "gamma", "hidden", "lr", "tau", "initial_alpha", "target_entropy_per_dim",
        "cvae_hidden", "latent_per_action", "latent_scale", "cvae_updates", "kl_weight", "q_scale", "zeta_star",
        "critic_layer_norm"]
    assert list(sac_cvae) == [*sac, *ADDED_SINCE] and sac["use_cvae"] is False
    # a field added to SAC's config since (at its legacy value) is left out of the identity
    sac = identity_dict(algorithm("sac").config())
    assert list(sac) == list(dataclasses.asdict(algorithm("sac").config()))[:-1]
    # the update as it was (the paper preset's): its identity dict is SAC's with use_cvae true, as before
    legacy = algorithm("sac-cvae").config(**ADDED_SINCE, **SACCVAEConfig.moved_defaults)
    assert identity_dict(legacy) == {**sac, "use_cvae": True}
    assert {**ADDED_SINCE, **SACCVAEConfig.moved_defaults}.items() <= PRESETS["paper"].algorithm["sac-cvae"].items()
    # today's defaults: the update with the CVAE frozen early and a residual, every field it moved in its identity
    today = identity_dict(algorithm("sac-cvae").config())
    assert set(today) == set(sac) | set(ADDED_SINCE) - {"cvae_fraction"}
    assert (today["residual"], today["residual_space"]) == (0.7, "pre-tanh")
    assert (today["q_scale"], today["cvae_updates"]) == (1.0, 475)
    # a config saved before the fields existed reads back as the update it ran, whatever the defaults
    saved = {**sac, "use_cvae": True}
    assert config_from_dict(SACCVAEConfig, saved, saved=True) == legacy
    changed_defaults = dataclasses.make_dataclass("Later", [("alpha_lr", float | None, setting(1e-3, legacy=None))],
                                                  bases=(SACCVAEConfig,))
    assert config_from_dict(changed_defaults, saved, saved=True).alpha_lr is None
    assert config_from_dict(changed_defaults, saved).alpha_lr == 1e-3
    assert type(algorithm("sac-cvae").config()) is SACCVAEConfig and type(algorithm("sac").config()) is SACConfig
    assert algorithm("sac-cvae").config(use_cvae=True).use_cvae  # a saved config states it: still read
    for name, wrong in (("sac-cvae", False), ("sac", True)):
        with pytest.raises(InvalidConfig, match="use_cvae.*choose the algorithm"):
            algorithm(name).config(use_cvae=wrong)
    with pytest.raises(ValueError, match="SACCVAE takes a SACCVAEConfig"):
        SACCVAE(6, per_agent_specs({"alice": 5}), SACConfig())


def deterministic_agent(cls):
    return cls(6, per_agent_specs({"alice": 5, "bob_0": 4}), cls.config_class(hidden=(32, 32)))


def test_ddpg_moves_actor_critic_and_targets_every_update():
    agent = deterministic_agent(DDPG)
    before = {name: parameters(getattr(agent, name)) for name in ("actor", "q", "actor_target", "q_target")}
    stats = agent.update(random_batch())
    assert finite(stats) and {"q_loss", "actor_loss"} <= set(stats)
    for name, old in before.items():
        assert changed(old, getattr(agent, name)), name


def test_td3_updates_its_actor_and_targets_only_every_policy_delay_updates():
    agent = deterministic_agent(TD3)
    assert agent.config.policy_delay == 2 and agent.q.n == 2
    agent.update(random_batch(seed=1))  # update 0: actor, critics and targets
    actor, target, q = parameters(agent.actor), parameters(agent.q_target), parameters(agent.q)
    stats = agent.update(random_batch(seed=2))  # update 1: the critics only
    assert "actor_loss" not in stats
    assert all(torch.equal(b, p) for b, p in zip(actor, agent.actor.parameters()))
    assert all(torch.equal(b, p) for b, p in zip(target, agent.q_target.parameters()))
    assert changed(q, agent.q)
    assert "actor_loss" in agent.update(random_batch(seed=3))  # update 2: the actor again
    assert changed(actor, agent.actor)


def test_exploration_noise_stays_in_the_action_box_and_the_mode_is_deterministic():
    torch.manual_seed(0)  # the networks' weights and the noise
    agent = deterministic_agent(TD3)
    inputs = {k: v for k, v in random_batch(n=256).items() if k in ("alice", "bob_0")}
    noisy, mode = agent.act(inputs), agent.act(inputs, deterministic=True)
    assert torch.equal(mode, agent.act(inputs, deterministic=True))
    noise = noisy - mode  # 2,048 draws; |mode| < 0.5 here, so 0.1 of noise is never clipped
    assert mode.abs().max() < 0.5 and abs(noise.mean().item()) < 0.01
    assert 0.09 < noise.std().item() < 0.11  # exploration_noise 0.1
    loud = TD3(6, per_agent_specs({"alice": 5, "bob_0": 4}), TD3.config_class(hidden=(32, 32), exploration_noise=2.0))
    wide = loud.act(inputs)
    assert wide.abs().max() == 1 and (wide.abs() == 1).float().mean() > 0.3  # clipped into the box


def test_generalised_advantages_match_a_hand_computation():
    gamma, lam = 0.9, 0.5
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [1.0], [1.5]])
    dones = torch.tensor([[0.0], [1.0], [0.0]])  # the episode ends after the second step
    last_value = torch.tensor([2.0])
    advantages, returns = generalised_advantages(rewards, values, dones, last_value, gamma, lam)
    delta2 = 3.0 + gamma * 2.0 - 1.5  # the new episode bootstraps from last_value
    delta1 = 2.0 - 1.0  # terminal: no bootstrap, and the next episode's advantage does not leak in
    delta0 = 1.0 + gamma * 1.0 - 0.5
    expected = torch.tensor([[delta0 + gamma * lam * delta1], [delta1], [delta2]])
    torch.testing.assert_close(advantages, expected)
    torch.testing.assert_close(returns, expected + values)


def test_a_ppo_update_makes_actions_with_a_positive_advantage_more_likely():
    torch.manual_seed(0)
    agent = PPO(6, per_agent_specs({"alice": 5, "bob_0": 4}), PPOConfig(hidden=(32, 32), batch_size=64, epochs=4))
    batch = random_batch(n=256)
    inputs = {k: batch[k] for k in ("state", "alice", "bob_0")}
    action, log_prob, value = agent.explore(inputs)
    advantage = action[:, 0]  # pushing alice's dx up is good
    rollout = dict(inputs, action=action, log_prob=log_prob, advantage=advantage, **{"return": value})
    mean_before = agent.act(inputs, deterministic=True)[:, 0].mean()
    stats = agent.update(rollout)
    assert finite(stats) and agent.updates == 4 * 4
    assert agent.act(inputs, deterministic=True)[:, 0].mean() > mean_before + 0.05
    assert 0 < stats["clip_fraction"] < 1  # the ratio was clipped for some samples, not all


def fit(cvae, action, condition, kl_weight, steps):
    """Train a CVAE on its ELBO (J_C) with Adam."""
    optimizer = torch.optim.Adam(cvae.parameters(), lr=3e-3)
    for _ in range(steps):
        loss, _ = cvae.loss(action, condition, kl_weight=kl_weight)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()


def test_the_cvae_reconstructs_a_fixed_synthetic_dataset():
    torch.manual_seed(0)
    condition = torch.rand(512, 3) * 2 - 1
    action = torch.tanh(torch.stack([condition[:, 0] + condition[:, 1], condition[:, 2] - 0.5 * condition[:, 0]], 1))
    condition, action = condition[None], action[None]  # an ensemble of one CVAE: [n = 1, B, ...]
    cvae = CVAE(2, 3, 4, hidden=(64, 64))
    first = cvae.loss(action, condition, kl_weight=0.05)[1].item()
    fit(cvae, action, condition, kl_weight=0.05, steps=600)
    with torch.no_grad():
        decoded = cvae.decode(torch.zeros(1, 512, 4), condition)
    error = ((decoded - action) ** 2).sum(-1).mean().item()
    assert error < first / 10  # the reconstruction error falls more than tenfold


@pytest.mark.slow
def test_actions_decoded_under_a_higher_advantage_earn_a_higher_q():
    # A bandit whose Q is known: Q(a) = -(a - 0.5)^2, V its mean under uniform actions.
    torch.manual_seed(0)
    action = torch.rand(2048, 1) * 2 - 1
    q = -(action - 0.5) ** 2
    zeta = torch.tanh(4.0 * (q - q.mean()))
    state = torch.zeros(2048, 1)
    condition = torch.cat([state, zeta], 1)
    cvae = CVAE(1, 2, 2, hidden=(64, 64))
    fit(cvae, action[None], condition[None], kl_weight=0.5, steps=800)
    with torch.no_grad():
        latent = torch.randn(1, 256, 2)
        quality = []
        for z in (-1.0, 0.0, 1.0):
            decoded = cvae.decode(latent, torch.cat([torch.zeros(1, 256, 1), torch.full((1, 256, 1), z)], -1))
            quality.append((-(decoded - 0.5) ** 2).mean().item())
    assert quality[0] < quality[1] < quality[2]


def trained_run(tmp_path, actor="per-agent", algo="sac-cvae"):
    trainer = Trainer("approach", TrainConfig(algo=algo, actor=actor, **TINY), algo_config=tiny_config(algo),
                      out=tmp_path)
    trainer.train()
    return trainer


def test_a_loaded_checkpoint_gives_the_saved_policys_actions(tmp_path):
    trainer = trained_run(tmp_path)
    sim = marjam.BatchedSimulator("approach", 5, seed=3)
    obs = sim.reset()
    saved_actions = trainer.policy().act(*obs)
    trained = load_trained(tmp_path)
    loaded = LearnedPolicy(trained.agent, trained.inputs(), trained.normalisers).act(*obs)
    np.testing.assert_allclose(loaded, saved_actions, rtol=1e-6, atol=1e-7)


@pytest.mark.slow
def test_resume_continues_the_step_count(tmp_path):
    trained_run(tmp_path)
    resumed = Trainer.resume(tmp_path, steps=192, progress=False)
    assert resumed.env_steps == 96 and resumed.agent.updates == 48
    resumed.train()  # (the policy it ends with may be an earlier evaluation's, the best)
    assert resumed.env_steps == 192 and resumed.learner.updates_done == 144
    assert load_checkpoint(tmp_path)["env_steps"] == 192


def test_a_crash_mid_write_leaves_the_latest_checkpoint_intact(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"env_steps": 1})

    def crash(fd):  # the new file is written, but the disk fills before it is safe
        raise OSError("disk full")

    monkeypatch.setattr("marjam.files.os.fsync", crash)
    with pytest.raises(OSError):
        save_checkpoint(path, {"env_steps": 2})
    monkeypatch.undo()
    assert load_checkpoint(path)["env_steps"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]


@pytest.mark.parametrize("algo", ["sac-cvae", "td3", "ppo"])
def test_decentralised_actions_depend_on_the_agents_own_observation_only(algo, tmp_path):
    trained_run(tmp_path, algo=algo)
    policy = DecentralisedPolicy.load(tmp_path)
    env = marjam.parallel_env("approach", seed=0)
    observations, _ = env.reset(seed=0)
    alice = policy.act("alice", observations["alice"])
    assert alice.shape == (4,) and alice.dtype == np.float32 and np.all(np.abs(alice) <= 1)
    scrambled = dict(observations, bob_0=observations["bob_0"] + 37.0)
    assert np.array_equal(policy.act_all(scrambled)["alice"], alice)
    assert not np.array_equal(policy.act_all(scrambled)["bob_0"], policy.act("bob_0", observations["bob_0"]))
    while env.agents:  # a plain PettingZoo loop
        observations, *_ = env.step(policy.act_all(observations))
    stochastic = DecentralisedPolicy.load(tmp_path, deterministic=False)
    torch.manual_seed(0)
    first = stochastic.act("bob_0", observations["bob_0"])
    assert not np.array_equal(first, stochastic.act("bob_0", observations["bob_0"]))


def test_a_joint_actor_cannot_act_decentralised(tmp_path):
    trained_run(tmp_path, actor="joint")
    with pytest.raises(ValueError, match="joint actor"):
        DecentralisedPolicy.load(tmp_path)


# --- defaults that follow from the algorithm and the scenario ------------------------------------


def test_the_lstm_is_sac_cvaes_and_pacing_levers_and_discount_move_only_where_the_budget_binds():
    from marjam.learning.algorithms import algo_config_for
    from marjam.runs.settings import resolve_train_config

    approach, budget = marjam.load_scenario("approach"), marjam.load_scenario("budget")
    for algo, lstm in (("sac-cvae", True), ("sac", False), ("ddpg", False), ("td3", False), ("ppo", False)):
        config = resolve_train_config(TrainConfig(algo=algo), approach)
        assert (config.predictor, config.budget_share) == (lstm, False)
        assert resolve_train_config(TrainConfig(algo=algo), budget).budget_share  # only where it binds
        assert (config.envs, config.updates_per_step) == (32, 0.125)  # the fast pace where it cannot bind
        paced = resolve_train_config(TrainConfig(algo=algo), budget)
        assert (paced.envs, paced.updates_per_step) == (8, 1.0)  # the paper's pace
        assert algo_config_for(algo, scenario=approach).gamma == 0.9  # the paper's where the budget cannot bind
        # where it binds SAC-CVAE's actor sees further (it paced the budget); the others keep the paper's
        assert algo_config_for(algo, scenario=budget).gamma == (0.97 if algo == "sac-cvae" else 0.9)
    # what a user sets wins: a flag, an experiment's algo_config, --gamma last
    assert not resolve_train_config(TrainConfig(algo="sac-cvae", predictor=False, budget_share=False), budget).budget_share
    mine = resolve_train_config(TrainConfig(envs=16, updates_per_step=0.25), budget)
    assert (mine.envs, mine.updates_per_step) == (16, 0.25)
    assert algo_config_for("sac", {"gamma": 0.95}).gamma == 0.95
    assert algo_config_for("sac", {"gamma": 0.95}, gamma=0.8).gamma == 0.8
    assert algo_config_for("sac-cvae", {"gamma": 0.95}, scenario=budget).gamma == 0.95
    assert algo_config_for("sac-cvae", gamma=0.8, scenario=budget).gamma == 0.8
    from marjam.runs.settings import PRESETS

    paper = PRESETS["paper"].algorithm["sac-cvae"]
    assert algo_config_for("sac-cvae", paper, scenario=budget).gamma == 0.9  # the paper's protocol, exactly


def test_the_fair_share_input_is_the_budget_left_per_slot_left_over_p_max():
    from marjam.learning.inputs import NetworkInputs

    scenario = marjam.load_scenario("budget")  # 400 mW over 100 slots, P_max 20 mW
    inputs, plain = NetworkInputs(scenario, budget_share=True), NetworkInputs(scenario)
    assert inputs.dims == {k: d + (2 if k == "state" else 1) for k, d in plain.dims.items()}
    assert inputs.names["alice"][-1] == "self.budget_share" and inputs.names["state"][-2:] == (
        "alice.budget_share", "bob_0.budget_share")
    sim = marjam.BatchedSimulator(scenario, num_envs=2, seed=0)
    batch = inputs.batch(*sim.reset())
    np.testing.assert_allclose(batch["state"][:, -2:], 400 / (100 * 20))  # 0.2 at the start
    full = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (2, 2, 1))  # every UAV at 20 mW
    for _ in range(10):
        sim.step(full)
    batch = inputs.batch(sim.obs_alice, sim.obs_bobs, sim.state)
    expected = (400 - 10 * 20) / (90 * 20)  # 200 mW left for 90 slots
    np.testing.assert_allclose(batch["alice"][:, -1], expected, rtol=1e-5)
    np.testing.assert_allclose(batch["bob_0"][:, -1], expected, rtol=1e-5)
    # decentralised execution reads the same value from the agent's own observation
    assert inputs.agent("bob_0", sim.obs_bobs[0, 0])[-1] == pytest.approx(expected, rel=1e-5)
    assert inputs.fair_share(0.5, 1.0) == pytest.approx(0.4)  # 400 mW for 50 slots: 8 of 20 mW a slot
    assert inputs.fair_share(0.99, 1.0) == 1.0  # clipped: 400 mW for the last slot is more than full power


def test_periodic_evaluations_use_validation_seeds_and_the_final_one_the_test_seeds(tmp_path):
    trainer = Trainer("budget", TrainConfig(algo="sac", **TINY), out=tmp_path, progress=False)
    assert trainer.config.budget_share and trainer.algo_config.gamma == 0.9
    assert trainer.evaluate()["seed"] == 2000
    result = trainer.train()
    assert result["seed"] == 1000 and json.loads((tmp_path / "eval.json").read_text())["seed"] == 1000
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["train"]["budget_share"] is True and saved["algorithm"]["gamma"] == 0.9
    policy = DecentralisedPolicy.load(tmp_path)  # the fair share is rebuilt from the checkpoint
    assert policy.inputs.budget_share


def test_the_progress_bar_counts_to_the_env_steps_the_copies_end_at():
    """4 copies step together: a 90-step budget ends at 92 env steps, and the bar's total is 92, not 90."""
    from marjam.learning.callbacks import ProgressBar

    trainer = Trainer("approach", TrainConfig(algo="sac", **{**TINY, "steps": 90}), progress=False)
    trainer.train()
    (bar,) = [c for c in trainer.callbacks if isinstance(c, ProgressBar)]
    assert trainer.env_steps == 92 and bar.bar.total == 92 and bar.shown == 92
