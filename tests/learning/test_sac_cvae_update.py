"""SAC-CVAE's update as docs/MODEL.md, "Algorithms", gives it: the temperature's own learning rate,
the regulariser's mean over the joint action, lambda without the entropy bonus, K as a fraction of
the run's updates, and the bounded residual actor beyond the paper."""

import math

import pytest
import torch
from test_learning import parameters, random_batch

from marjam.learning.actors import per_agent_specs
from marjam.learning.sac import SACCVAE, SACCVAEConfig

SPECS = {"alice": 5, "bob_0": 4}  # two actors of 4 actions: a joint action of 8


def agent(**config):
    torch.manual_seed(0)
    return SACCVAE(6, per_agent_specs(SPECS), SACCVAEConfig(hidden=(32, 32), cvae_hidden=(32, 32), **config))


def policy_terms(sac_cvae, seed=0):
    """The refined J_pi's statistics and parts on a replay batch, drawn from a fixed stream."""
    batch = random_batch(seed=seed)
    torch.manual_seed(1)
    x = sac_cvae.stack_inputs(batch)
    value = sac_cvae.value(batch["state"]).squeeze(-1)
    q_buffer = sac_cvae.q(batch["state"], batch["action"])
    return sac_cvae._policy_losses(batch, x, value, q_buffer, sac_cvae.alpha.detach())


def test_the_regulariser_is_the_mean_over_the_joint_action_unless_summed():
    mean, summed = (policy_terms(agent(regulariser=r))[3]["regulariser"] for r in ("mean", "sum"))
    assert summed == pytest.approx(8 * mean, rel=1e-5)


def test_the_temperature_moves_at_its_own_learning_rate():
    for alpha_lr, step in ((1e-2, 1e-2), (None, 3e-4)):  # None: the networks' lr; Adam's first step is lr
        sac_cvae = agent(alpha_lr=alpha_lr)
        before = sac_cvae.log_alpha.item()
        sac_cvae.update(random_batch())
        assert abs(sac_cvae.log_alpha.item() - before) == pytest.approx(step, rel=1e-3)


def test_the_temperature_falls_no_lower_than_its_floor():
    """From 0.1 at a learning rate of 0.1 the temperature falls (the entropy is far above its
    target) past 0.05 within 20 updates; with the floor at 0.05 it stops there."""
    alphas = {}
    for floor in (0.0, 0.05):
        sac_cvae = agent(alpha_lr=0.1, alpha_min=floor)
        trace = []
        for seed in range(20):
            sac_cvae.update(random_batch(seed=seed))
            trace.append(sac_cvae.alpha.item())
        alphas[floor] = trace
    assert alphas[0.0][-1] < 0.02 and alphas[0.0] == sorted(alphas[0.0], reverse=True)
    assert min(alphas[0.05]) == pytest.approx(0.05, rel=1e-6) and alphas[0.05][-1] == pytest.approx(0.05, rel=1e-6)
    assert alphas[0.05][0] == pytest.approx(alphas[0.0][0])  # above the floor the two agree


def test_lambda_is_taken_on_the_q_less_the_entropy_bonus_the_soft_critic_carries():
    for without in (True, False):
        sac_cvae = agent(lambda_without_bonus=without, initial_alpha=0.5, q_normalised=True, q_scale=2.5)
        _, q_new, log_prob, stats, _ = policy_terms(sac_cvae)
        gamma, alpha = sac_cvae.config.gamma, 0.5
        bonus = gamma * alpha * -log_prob.detach().mean() / (1 - gamma) if without else 0.0
        assert stats["q_weight"] == pytest.approx(2.5 / float((q_new.detach() - bonus).abs().mean()), rel=1e-5)


def test_lambda_is_q_scale_itself_where_the_q_is_not_normalised():
    normalised, fixed = (policy_terms(agent(q_normalised=n, q_scale=1.5))[3]["q_weight"] for n in (True, False))
    assert fixed == pytest.approx(1.5) and normalised != pytest.approx(1.5)


def test_the_cvae_trains_for_its_fraction_of_the_planned_updates_then_is_frozen():
    sac_cvae = agent(cvae_fraction=0.5)
    assert sac_cvae.cvae_updates == 475  # outside a run nothing is planned: K is cvae_updates
    sac_cvae.planned_updates = 4
    assert sac_cvae.cvae_updates == 2
    trained = []
    for seed in range(4):
        before = parameters(sac_cvae.cvae)
        stats = sac_cvae.update(random_batch(seed=seed))
        trained.append("cvae_loss" in stats and not all(torch.equal(b, p)
                                                        for b, p in zip(before, sac_cvae.cvae.parameters())))
    assert trained == [True, True, False, False]


def test_the_residual_moves_the_decoded_action_by_at_most_its_range_which_grows_over_k():
    sac_cvae = agent(residual=0.3, residual_space="action", cvae_fraction=0.5)
    assert sac_cvae.target_entropy == -2 * (2 * 4 + 4)  # two actors, each 8 latents and 4 residuals
    sac_cvae.planned_updates = 8  # K = 4
    x = sac_cvae.stack_inputs(random_batch(seed=5))
    ranges = []
    for seed in range(6):
        ranges.append(sac_cvae.residual_range)
        sac_cvae.update(random_batch(seed=seed))
    assert ranges == pytest.approx([0.0, 0.075, 0.15, 0.225, 0.3, 0.3])
    # at its full range the executed action is the decoded one plus at most 0.3, clipped
    torch.manual_seed(2)
    acted, _ = sac_cvae._actors(x)
    torch.manual_seed(2)
    sample, _ = sac_cvae.actor(sac_cvae._condition(x, torch.ones(x.shape[1], 1)))
    decoded = sac_cvae.cvae.decode(sample[..., :8], sac_cvae._condition(x, torch.ones(x.shape[1], 1)))
    assert torch.allclose(acted, (decoded + 0.3 * sample[..., 8:]).clamp(-1, 1))
    assert (sample[..., 8:].abs() <= 1).all() and not torch.allclose(acted, decoded)
    assert torch.equal(sac_cvae._actors(x, decoder_only=True)[0], sac_cvae.cvae.decode(
        torch.zeros(2, 16, 8), sac_cvae._condition(x, torch.ones(x.shape[1], 1))))  # switched off: no residual


def test_a_pre_tanh_residual_moves_the_action_inside_the_decoders_tanh_and_never_onto_a_bound():
    # each actor's last entry (a UAV's power) decoded near its lower bound, p = -1 (power 0)
    spaces = {space: agent(residual=0.3, residual_space=space, cvae_updates=0) for space in ("action", "pre-tanh")}
    x = spaces["action"].stack_inputs(random_batch(seed=5))
    acted = {}
    for space, sac_cvae in spaces.items():
        with torch.no_grad():
            sac_cvae.cvae.decoder[-1].bias[..., -1] = -3.0  # tanh(-3) = -0.995
            sac_cvae.cvae.decoder[-1].weight[..., -1] = 0.0
        assert math.isclose(sac_cvae.residual_range, 0.3)  # K = 0: the full range from the start
        torch.manual_seed(2)
        acted[space], _ = sac_cvae._actors(x)
    torch.manual_seed(2)
    sac_cvae = spaces["pre-tanh"]
    condition = sac_cvae._condition(x, torch.ones(x.shape[1], 1))
    sample, _ = sac_cvae.actor(condition)
    pre_tanh = sac_cvae.cvae.decoder(torch.cat([sample[..., :8], condition], dim=-1))
    assert torch.allclose(acted["pre-tanh"], torch.tanh(pre_tanh + 0.3 * sample[..., 8:]))
    power = {space: a[..., -1] for space, a in acted.items()}
    pushed_down = 0.3 * sample[..., -1] < -0.01  # residuals past the 0.005 left above p = -1
    assert pushed_down.any()
    assert (power["action"][pushed_down] == -1.0).all()  # clipped: the UAV silent
    assert (power["pre-tanh"] > -1.0).all()  # a factor on the power left, never none
    assert torch.allclose(power["pre-tanh"] + 1, (1 + math.tanh(-3.0)) * torch.exp(0.6 * sample[..., -1]), rtol=0.02)


def test_without_a_residual_the_actor_picks_latents_only_on_their_scale():
    sac_cvae = agent(residual=0.0)
    assert sac_cvae.target_entropy == -2 * 8 and sac_cvae.actor.scale == 2.0
    assert math.isclose(sac_cvae.residual_range, 0.0)


def test_a_behaviour_value_head_regresses_on_the_td_targets_and_gives_zeta():
    sac_cvae = agent(zeta_value="behaviour")
    batch = random_batch()
    target = sac_cvae._td_target(batch)
    with torch.no_grad():
        before = float(0.5 * ((sac_cvae.behaviour_value(batch["state"]).squeeze(-1) - target) ** 2).mean())
    for _ in range(200):
        stats = sac_cvae.update(batch)
    assert stats["behaviour_value_loss"] < before / 2  # (the target moves a little with V_target's soft update)
    # zeta is the buffer action's Q over the behaviour value, not over the soft V of J_V
    _, _, _, _, extras = policy_terms(sac_cvae)
    with torch.no_grad():
        q = sac_cvae.q(batch["state"], batch["action"]).min(0).values
        expected = torch.tanh(q - sac_cvae.behaviour_value(batch["state"]).squeeze(-1))
    assert torch.allclose(extras["zeta"].squeeze(-1), expected)
    assert not hasattr(agent(zeta_value="policy"), "behaviour_value")  # the paper's zeta: no second head
