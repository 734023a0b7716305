"""The paper's equations, checked by hand (docs/MODEL.md, "Actions and hard constraints" to "Reward and penalties")."""

import numpy as np
import pytest

from marjam.physics.channels import (
    clipped_secrecy_bps_hz,
    free_space_gain,
    free_space_loss_db,
    loss_db_to_gain,
    rate_bps_hz,
    rician_power_gain,
    u2v_path_loss_db,
)
from marjam.physics.energy import propulsion_power_w, slot_energy_j
from marjam.physics.eves import push_out_horizontally, wrap_angle_rad
from marjam.physics.reward import interference_penalty_db, rate_penalty
from marjam.physics.slot import SlotConstants, slot_outcome
from marjam.physics.uav import (
    clip_to_box,
    horizontal_displacement_m,
    norm_clip_scale,
    power_action_for,
    transmit_power_w,
)

PROPULSION = (79.86, 88.63, 120.0, 4.03, 0.6, 1.225, 0.05, 0.503)


def test_free_space_loss_at_100_m_and_2_4_ghz_is_80_05_db():
    assert free_space_loss_db(100.0, 2.4e9) == pytest.approx(80.05, abs=0.005)


def test_free_space_gain_is_the_loss_in_linear_terms():
    d = np.array([0.5, 1.0, 37.0, 100.0, 5000.0])
    np.testing.assert_allclose(free_space_gain(d, 2.4e9), loss_db_to_gain(free_space_loss_db(d, 2.4e9)), rtol=1e-12)


def test_u2v_loss_at_the_reference_distance_is_the_offset():
    assert u2v_path_loss_db(2600.0, 2600.0, 1.5, 116.7, 0.0) == pytest.approx(116.7)
    # shadowing adds in dB; the distance is floored at 1 m
    assert u2v_path_loss_db(2600.0, 2600.0, 1.5, 116.7, 3.0) == pytest.approx(119.7)
    assert u2v_path_loss_db(0.0, 2600.0, 1.5, 116.7, 0.0) == u2v_path_loss_db(1.0, 2600.0, 1.5, 116.7, 0.0)


def test_physics_functions_are_vectorised_over_a_batch_axis():
    d = np.full((8, 3), 2600.0)
    assert u2v_path_loss_db(d, 2600.0, 1.5, 116.7, np.zeros((8, 3))).shape == (8, 3)
    assert propulsion_power_w(np.zeros((4, 2)), *PROPULSION).shape == (4, 2)


def test_rician_gain_without_scattering_is_the_los_share_k_over_1_plus_k_and_its_mean_is_one():
    assert rician_power_gain(31.3, 0.0, 0.0) == pytest.approx(31.3 / 32.3)  # h = 0: the LoS path alone
    rng = np.random.default_rng(0)
    samples = rician_power_gain(31.3, rng.standard_normal(200_000), rng.standard_normal(200_000))
    assert samples.mean() == pytest.approx(1.0, abs=0.005)


def test_propulsion_power_at_hover_is_p0_plus_pi():
    assert propulsion_power_w(0.0, *PROPULSION) == pytest.approx(79.86 + 88.63)


def test_propulsion_power_is_lowest_between_9_and_12_mps():
    v = np.linspace(0.0, 30.0, 3001)
    p = propulsion_power_w(v, *PROPULSION)
    assert 9.0 < v[np.argmin(p)] < 12.0
    assert p.min() == pytest.approx(126.0, abs=0.05)


def test_slot_energy_adds_kinetic_and_potential_terms():
    # 1 s at 168.49 W, accelerate 0 -> 5 m/s, climb 2 m, 2 kg
    assert slot_energy_j(168.49, 1.0, 2.0, 5.0, 0.0, 2.0) == pytest.approx(168.49 + 25.0 + 2 * 9.81 * 2)
    # descending and slowing down can make a slot's energy negative
    assert slot_energy_j(0.0, 1.0, 2.0, 0.0, 5.0, -1.0) < 0


def test_rate_is_shannon_over_interference_plus_noise():
    assert rate_bps_hz(3.0, 0.5, 0.5) == pytest.approx(2.0)


def test_horizontal_move_is_clipped_to_the_speed_limit():
    dx, dy = horizontal_displacement_m(1.0, 1.0, 20.0, 1.0)
    assert np.hypot(dx, dy) == pytest.approx(20.0)
    assert horizontal_displacement_m(0.3, 0.4, 20.0, 2.0) == pytest.approx((12.0, 16.0))


def test_the_norm_clip_scales_a_long_vector_down_to_its_limit_and_leaves_a_short_one():
    assert norm_clip_scale(50.0, 20.0, 1.0) == pytest.approx(0.4)  # a 50 m step cut to 20 m
    assert norm_clip_scale(12.0, 20.0, 1.0) == 1.0
    assert norm_clip_scale(0.0, 20.0, 1.0) == 1.0 and norm_clip_scale(3.0, 0.0, 1.0) == 0.0
    assert norm_clip_scale(np.sqrt(2.0), 1.0, 20.0) == pytest.approx(20.0 / np.sqrt(2.0))  # an action, to metres


def test_the_power_map_inverted_gives_back_the_action_and_clips_it():
    p = np.array([-1.0, -0.5, 0.0, 1.0])
    np.testing.assert_allclose(power_action_for(transmit_power_w(p, 0.001, 0.004, 1.0), 0.001, 0.004), p,
                               atol=1e-12)
    np.testing.assert_array_equal(power_action_for(np.array([0.0, 0.01]), 0.001, 0.004), [-1.0, 1.0])
    np.testing.assert_array_equal(power_action_for(np.array([0.003]), 0.004, 0.004), [-1.0])  # P_min = P_max


def test_clip_to_box_keeps_a_uav_on_its_boundary():
    assert clip_to_box(215.0, 100.0, 200.0) == 200.0
    assert clip_to_box(99.0, 100.0, 200.0) == 100.0


def test_power_maps_onto_its_range_and_never_exceeds_the_budget():
    assert transmit_power_w(-1.0, 0.0, 0.02, 1.0) == 0.0
    assert transmit_power_w(1.0, 0.0, 0.02, 1.0) == pytest.approx(0.02)
    assert transmit_power_w(0.0, 0.0, 0.02, 1.0) == pytest.approx(0.01)
    assert transmit_power_w(1.0, 0.0, 0.02, 0.005) == pytest.approx(0.005)
    assert transmit_power_w(1.0, 0.0, 0.02, 0.0) == 0.0


def test_clipped_secrecy_is_the_rate_difference_floored_at_zero():
    assert clipped_secrecy_bps_hz(3.0, 1.25) == 1.75
    assert clipped_secrecy_bps_hz(1.0, 2.0) == 0.0


def test_a_slot_outcome_by_hand_one_jammer_two_eves():
    # noise 1 W and unit gains keep the rates round: R_M = log2(1 + 3 / (1 + 1)) ...
    c = SlotConstants(antenna_gain=1.0, noise_w=1.0, r_min_bps_hz=0.5, interference_max_w=0.5, w_secrecy=0.6,
                      w_energy=0.4, mu_secrecy=1.0, mu_energy=1e-3, mu_rate_penalty=10.0, mu_interference_penalty=1.0)
    power = np.array([[3.0, 1.0]])
    u2v = np.array([[1.0, 1.0]])
    u2u = np.array([[[1.0 / 3.0, 1.0], [0.0, 1.0]]])  # Eve 0 hears Alice at 1 W, no jammer; Eve 1 at 3 W, and him
    rate_eve, secrecy_eve = np.zeros((1, 2)), np.zeros((1, 2))
    out = slot_outcome(0, power, u2v, u2u, 250.0, c, rate_eve, secrecy_eve)
    rate_mu = np.log2(1.0 + 3.0 / 2.0)
    np.testing.assert_allclose(rate_eve[0], [1.0, np.log2(1.0 + 3.0 / 2.0)])
    np.testing.assert_allclose(secrecy_eve[0], [rate_mu - 1.0, 0.0], atol=1e-15)
    assert out.rate_mu == pytest.approx(rate_mu)
    assert out.secrecy == 0.0 and out.secrecy_unclipped == pytest.approx(0.0, abs=1e-15)  # Eve 1 hears all the MU does
    assert out.interference_w == 1.0 and out.interference_violated and not out.rate_violated
    assert out.interference_term == pytest.approx(-10.0 * np.log10(2.0))  # 1 W against I_0 = 0.5 W: 3.01 dB over
    assert out.energy_term == pytest.approx(-0.4 * 1e-3 * 250.0)
    assert out.reward == out.secrecy_term + out.energy_term + out.rate_term + out.interference_term


def test_rate_penalty_grows_with_the_violation():
    assert rate_penalty(0.002, 0.0014) == 0.0
    assert rate_penalty(0.0007, 0.0014) == pytest.approx(0.5)
    assert rate_penalty(0.0, 0.0014) == pytest.approx(1.0)


def test_interference_penalty_is_the_excess_in_db():
    i0 = 1e-10
    assert interference_penalty_db(0.5e-10, i0) == 0.0
    assert interference_penalty_db(1e-9, i0) == pytest.approx(10.0)


def test_wrap_angle_maps_into_minus_pi_to_pi():
    a = wrap_angle_rad(np.array([np.pi, -np.pi, 3 * np.pi, 0.5, -7.0]))
    np.testing.assert_allclose(a, [np.pi, np.pi, np.pi, 0.5, -7.0 + 2 * np.pi])


def test_eve_too_close_to_alice_is_pushed_out_to_the_minimum_distance_keeping_its_altitude():
    x, y = push_out_horizontally(110.0, 100.0, 70.0, 100.0, 100.0, 60.0, 30.0)
    assert np.sqrt((x - 100) ** 2 + (y - 100) ** 2 + 10 ** 2) == pytest.approx(30.0)
    assert y == pytest.approx(100.0)  # radially
    assert push_out_horizontally(200.0, 100.0, 60.0, 100.0, 100.0, 60.0, 30.0) == (200.0, 100.0)
