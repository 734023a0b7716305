"""The offline upper bound: the shared physics on torch, the deterministic model against the
simulator, and an optimum that beats its start while keeping every hard constraint."""

import dataclasses as dc
import json
import time
import types

import numpy as np
import pytest
import torch
from conftest import recorded_episode, replace_in, spec3_geometry
from numba import njit

from marjam.analysis.upper_bound import (
    actions_for,
    constraint_violations,
    deterministic_objective,
    episode_key,
    upper_bound,
    upper_bounds,
    warm_starts,
)
from marjam.physics import autograd
from marjam.physics.channels import (
    clipped_secrecy_bps_hz,
    free_space_gain,
    loss_db_to_gain,
    rate_bps_hz,
    u2v_path_loss_db,
    w_to_dbm,
)
from marjam.physics.energy import propulsion_power_w, slot_energy_j
from marjam.physics.reward import interference_penalty_db, rate_penalty
from marjam.physics.slot import slot_outcome
from marjam.policies import HoverPolicy, RandomPolicy
from marjam.sim.simulator import BatchedSimulator

torch.set_num_threads(1)

SLOTS = 30
SEED = 1000
PROPULSION = (79.86, 88.63, 120.0, 4.03, 0.6, 1.225, 0.05, 0.503)


def deterministic_scenario(jamming=True):
    """The still geometry of docs/MODEL.md, "Channels and rates", for 30 slots, with the vessel under way (so the MU moves) and a
    static Eve 15 m north of Alice's box, inside the jammer's.  Alice, drawn north towards the
    MU, would keep about 110 m from the Eve; a 127 m security distance binds.  She starts in
    her box's far corner, 135 m from the Eve, so a hovering episode never pushes it out."""
    s = spec3_geometry(jamming)
    s = replace_in(s, **{"time.slots": SLOTS, "vessel.surge_speed_mps": 1.0,
                         "constraints.eve_min_distance_to_alice_m": 127.0})
    return dc.replace(s, alice=dc.replace(s.alice, start=(100.0, 100.0, 50.0)),
                      bobs=(dc.replace(s.bobs[0], box=dc.replace(s.bobs[0].box, min=(120.0, 200.0, 50.0),
                                                                 max=(220.0, 300.0, 70.0)),
                                       start=(200.0, 280.0, 60.0)),),
                      eves=(dc.replace(s.eves[0], start=(170.0, 215.0, 60.0)),))


def record(scenario, policy):
    return recorded_episode(scenario, policy, SEED)


def replay(scenario, positions_m, powers_w):
    """Total reward, and the positions flown, of a trajectory fed to the simulator as actions."""
    sim = BatchedSimulator(scenario, num_envs=1, seed=SEED, autoreset=False)
    sim.reset()
    flown, total = [sim.uav_pos[0].copy()], 0.0
    for action in actions_for(scenario, positions_m, powers_w):
        sim.step(action[None])
        total += float(sim.reward[0])
        flown.append(sim.uav_pos[0].copy())
    return total, np.array(flown)


@pytest.fixture(scope="module")
def scenario():
    return deterministic_scenario()


@pytest.fixture(scope="module")
def random_episode(scenario):
    return record(scenario, RandomPolicy(2, seed=3))


@pytest.fixture(scope="module")
def hover_episode(scenario):
    return record(scenario, HoverPolicy(scenario))


BOUND_CALL_S = []
"""How long the `bound` fixture's call took, as the test measured it."""


@pytest.fixture(scope="module")
def bound(scenario, hover_episode):
    begun = time.perf_counter()
    result = upper_bound(scenario, hover_episode, max_iterations=600)
    BOUND_CALL_S.append(time.perf_counter() - begun)
    return result


# --- the physics, rebound onto torch -----------------------------------------

CASES = [
    (u2v_path_loss_db, (np.array([0.2, 1.0, 95.0, 2600.0]), 2600.0, 1.5, 116.7, np.array([0.0, 2.0, -1.0, 0.0]))),
    (loss_db_to_gain, (np.array([80.0, 116.7]),)),
    (free_space_gain, (np.array([0.0, 1.0, 37.0, 5000.0]), 2.4e9)),
    (rate_bps_hz, (np.array([1e-12, 1e-9]), np.array([0.0, 3e-12]), 2e-14)),
    (w_to_dbm, (np.array([0.0, 1e-3, 0.02]),)),
    (propulsion_power_w, (np.array([0.0, 4.0, 10.2, 20.0]), *PROPULSION)),
    (slot_energy_j, (np.array([168.49, 126.0]), 1.0, 2.0, np.array([0.0, 10.0]), np.array([5.0, 0.0]),
                     np.array([-2.0, 3.0]))),
    (rate_penalty, (np.array([0.0, 0.0007, 0.0014, 2.0]), 0.0014)),
    (interference_penalty_db, (np.array([0.0, 4e-11, 4e-10]), 3.98e-11)),
]


@pytest.mark.parametrize("fn, args", CASES, ids=[fn.py_func.__name__ for fn, _ in CASES])
def test_rebound_physics_gives_the_numba_numbers_on_torch_tensors(fn, args):
    expected = fn(*args)
    got = autograd.on_namespace(fn)(*(torch.as_tensor(a) if isinstance(a, np.ndarray) else a for a in args))
    assert isinstance(got, torch.Tensor)
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-12, atol=1e-300)


def test_gradients_flow_through_the_rebound_physics():
    # d/dv of the propulsion power, against a central difference of the numba function
    speed = torch.tensor([2.0, 10.2, 18.0], dtype=torch.float64, requires_grad=True)
    autograd.on_namespace(propulsion_power_w)(speed, *PROPULSION).sum().backward()
    v, h = speed.detach().numpy(), 1e-5
    numeric = (propulsion_power_w(v + h, *PROPULSION) - propulsion_power_w(v - h, *PROPULSION)) / (2 * h)
    np.testing.assert_allclose(speed.grad.numpy(), numeric, rtol=1e-6)
    assert abs(speed.grad[1]) < 0.1  # the minimum-power speed, about 10.2 m/s (docs/MODEL.md, "UAV energy")
    # the rate: d/dS log2(1 + S / (I + N)) = 1 / ((I + N + S) ln 2)
    signal = torch.tensor(3.0, dtype=torch.float64, requires_grad=True)
    autograd.on_namespace(rate_bps_hz)(signal, 1.0, 1.0).backward()
    assert float(signal.grad) == pytest.approx(1.0 / (5.0 * np.log(2.0)))


def test_all_scalar_calls_are_lifted_and_missing_numpy_calls_refused():
    # rate_penalty calls np.maximum(r_min, 1e-300) on two scalars: array-API functions want an array
    assert float(autograd.on_namespace(rate_penalty)(torch.tensor(0.0007, dtype=torch.float64), 0.0014)) == \
        pytest.approx(0.5)
    with pytest.raises(NotImplementedError, match="log10"):
        autograd.on_namespace(w_to_dbm, types.SimpleNamespace(maximum=np.maximum))

    @njit
    def calls_a_compiled_helper(x):
        return np.sqrt(rate_penalty(x, 1.0))

    assert autograd.numpy_attributes(calls_a_compiled_helper) == {"sqrt"}
    value = autograd.on_namespace(calls_a_compiled_helper)(torch.tensor([0.75], dtype=torch.float64))
    assert float(value[0]) == pytest.approx(0.5)


def test_the_kernel_and_the_upper_bound_compose_a_slot_with_one_function():
    # the slots the kernel just stepped, recomposed on torch from its own link gains, all copies at once
    sim = BatchedSimulator("extended", num_envs=5, seed=2)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(7):
        sim.step(rng.uniform(-1, 1, (5, sim.n_uavs, 4)))
    rate_eve, secrecy_eve = torch.zeros(5, sim.n_eves, dtype=torch.float64), torch.zeros(5, sim.n_eves,
                                                                                          dtype=torch.float64)
    out = autograd.on_namespace(slot_outcome)(
        ..., torch.as_tensor(sim.uav_power), torch.as_tensor(sim._links.u2v_gain),
        torch.as_tensor(sim._links.u2u_gain), torch.as_tensor(sim.energy_j.sum(axis=1)), sim._params, rate_eve,
        secrecy_eve)
    np.testing.assert_allclose(rate_eve.numpy(), sim.rate_eve, rtol=1e-12)
    np.testing.assert_allclose(secrecy_eve.numpy(), sim.secrecy_eve, rtol=1e-12, atol=1e-12)
    for name, kernel_value in [("rate_mu", sim.rate_mu), ("secrecy", sim.secrecy), ("reward", sim.reward),
                               ("interference_w", sim.interference_w), ("rate_term", sim.reward_terms[:, 2])]:
        np.testing.assert_allclose(getattr(out, name).numpy(), kernel_value, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_clip_at_zero_secrecy_passes_the_gradient_the_clamp_did():
    # np.fmax on torch: at R_M = R_E the clip's own gradient, 1 (torch's maximum would halve it)
    rate_mu = torch.tensor([1.0, 1.0, 1.0], dtype=torch.float64, requires_grad=True)
    autograd.on_namespace(clipped_secrecy_bps_hz)(rate_mu, torch.tensor([0.5, 1.0, 2.0], dtype=torch.float64)).sum() \
        .backward()
    np.testing.assert_array_equal(rate_mu.grad.numpy(), [1.0, 1.0, 0.0])


# --- the deterministic model is the simulator's --------------------------------

@pytest.mark.parametrize("policy", ["random", "hover"])
def test_deterministic_objective_of_a_static_eve_fading_off_episode_is_the_simulators_total(
        scenario, policy, random_episode, hover_episode):
    episode = random_episode if policy == "random" else hover_episode
    d = deterministic_objective(scenario, episode)
    assert d["total_reward"] == pytest.approx(float(episode.reward.sum()), rel=1e-9, abs=1e-9)
    assert d["total_secrecy_rate"] == pytest.approx(float(episode.secrecy.sum()), rel=1e-9, abs=1e-9)
    assert d["total_energy_j"] == pytest.approx(float(episode.energy_j.sum()), rel=1e-9)


def test_deterministic_objective_scores_a_faded_episode_at_its_mean_channel(scenario, hover_episode):
    faded = replace_in(scenario, **{"channel.u2v.small_scale_fading": True, "channel.u2v.shadowing_std_db": 2.0})
    episode = record(faded, HoverPolicy(faded))
    mean_channel = hover_episode  # the same flight, fading and shadowing off
    np.testing.assert_array_equal(episode.uav_pos, mean_channel.uav_pos)
    assert deterministic_objective(faded, episode)["total_reward"] == pytest.approx(
        float(mean_channel.reward.sum()), rel=1e-9)
    assert float(episode.reward.sum()) != pytest.approx(float(mean_channel.reward.sum()), rel=1e-6)


# --- the bound ------------------------------------------------------------------

@pytest.mark.slow
def test_upper_bound_beats_its_start_and_reports_the_gap(scenario, hover_episode, bound):
    start = deterministic_objective(scenario, hover_episode)
    assert bound.start == start
    assert bound.improved
    assert bound.total_reward > start["total_reward"] + 10.0  # hovering leaves a lot on the table
    assert bound.gap == pytest.approx(bound.total_reward - start["total_reward"])
    assert 0 < bound.iterations <= 600
    assert 0.9 * BOUND_CALL_S[-1] <= bound.wall_s <= BOUND_CALL_S[-1]  # the call's own time, in seconds


def test_upper_bound_solution_keeps_every_hard_constraint(scenario, hover_episode, bound):
    s, pos, power = scenario, bound.positions_m, bound.powers_w
    assert pos.shape == (SLOTS + 1, 2, 3) and power.shape == (SLOTS, 2)
    np.testing.assert_array_equal(pos[0], hover_episode.uav_pos[0])
    for u, agent in enumerate([s.alice, s.bobs[0]]):
        assert np.all(pos[:, u] >= np.array(agent.box.min) - 1e-9)
        assert np.all(pos[:, u] <= np.array(agent.box.max) + 1e-9)
    step = np.diff(pos, axis=0)
    assert np.all(np.hypot(step[..., 0], step[..., 1]) <= s.uav.max_speed_h_mps * s.time.slot_s * (1 + 1e-9))
    assert np.all(np.abs(step[..., 2]) <= s.uav.max_speed_v_mps * s.time.slot_s * (1 + 1e-9))
    c = s.constraints
    assert np.all(power >= c.p_min_mw * 1e-3) and np.all(power <= c.p_max_mw * 1e-3 * (1 + 1e-12))
    assert np.all(power.sum(axis=0) <= c.p_total_mw * 1e-3 * (1 + 1e-9))
    eve = hover_episode.eve_pos[1:, 0]
    np.testing.assert_array_equal(eve, np.broadcast_to(s.eves[0].start, eve.shape))  # never pushed
    distance = np.linalg.norm(pos[1:, 0] - eve, axis=-1)
    assert distance.min() >= c.eve_min_distance_to_alice_m * (1 - 1e-6)
    # the security distance is what holds Alice back from the MU: it binds (at the fixture's 600
    # iterations the optimum comes to within 0.5% of it)
    assert distance.min() == pytest.approx(c.eve_min_distance_to_alice_m, rel=5e-3)
    assert bound.max_constraint_violation <= 1e-6
    assert max(constraint_violations(scenario, hover_episode, pos, power).values()) <= 1e-6


def test_upper_bound_replayed_in_the_simulator_earns_its_total_reward(scenario, bound):
    total, flown = replay(scenario, bound.positions_m, bound.powers_w)
    assert total == pytest.approx(bound.total_reward, rel=1e-6)
    np.testing.assert_allclose(flown, bound.positions_m, atol=1e-6)


def test_upper_bound_without_jamming_optimises_alice_alone(scenario):
    nojam = dc.replace(scenario, jamming=False)
    episode = record(nojam, HoverPolicy(nojam))
    result = upper_bound(nojam, episode, max_iterations=600)
    assert result.agents == ["alice"] and result.positions_m.shape == (SLOTS + 1, 1, 3)
    assert result.total_reward >= result.start["total_reward"]
    total, _ = replay(nojam, result.positions_m, result.powers_w)
    assert total == pytest.approx(result.total_reward, rel=1e-6)


def test_upper_bound_with_no_iterations_is_the_best_of_its_warm_starts(scenario, random_episode):
    result = upper_bound(scenario, random_episode, max_iterations=0)
    assert result.iterations == 0
    starts = warm_starts(scenario, random_episode)
    assert [label for label, _, _ in starts][:1] == ["random"]  # the episode's own first, by its policy
    assert {"heuristic", "greedy", "hover", "random 1", "random 2"} <= {label for label, _, _ in starts}
    assert result.warm_starts.keys() == {label for label, _, _ in starts}
    feasible = [v for v in result.warm_starts.values() if v is not None]
    assert len(feasible) >= 2  # the heuristic's pushes the static Eve away, so its start breaks the distance
    assert result.total_reward == pytest.approx(max(feasible), rel=1e-12)
    assert result.total_reward >= result.start["total_reward"]
    own = warm_starts(scenario, random_episode)[0]
    np.testing.assert_array_equal(own[1], random_episode.uav_pos)
    np.testing.assert_array_equal(own[2], random_episode.uav_power_w)


class AliceStillRandomRest(RandomPolicy):
    """Random actions, but Alice keeps her place (so she never pushes the Eve away)."""

    def act(self, obs_alice, obs_bobs, state):
        actions = super().act(obs_alice, obs_bobs, state)
        actions[:, 0, :3] = 0.0
        return actions


@pytest.mark.slow
def test_the_bound_of_an_episode_does_not_depend_on_whose_trajectory_came_with_it(scenario, hover_episode, bound,
                                                                                tmp_path):
    other = record(scenario, AliceStillRandomRest(2, seed=5))
    np.testing.assert_array_equal(other.eve_pos, hover_episode.eve_pos)  # the same tracks ...
    assert np.abs(other.uav_pos - hover_episode.uav_pos).max() > 10.0  # ... another trajectory
    assert episode_key(scenario, other, 600) == episode_key(scenario, hover_episode, 600)
    from_hover, from_other = bound, upper_bound(scenario, other, max_iterations=600)  # the fixture's 600
    assert from_other.total_reward == pytest.approx(from_hover.total_reward, rel=0.01)
    assert from_other.start != from_hover.start  # each measured from its own trajectory
    # with a cache, each later episode of the key starts from its own trajectory only, and the
    # highest bound found is every method's
    first = upper_bound(scenario, hover_episode, max_iterations=600, cache=tmp_path)
    second = upper_bound(scenario, other, max_iterations=600, cache=tmp_path)
    assert second.key == first.key and second.total_reward >= first.total_reward
    assert set(second.warm_starts) == set(first.warm_starts) | {"random"}
    for episode in (hover_episode, other):
        again = upper_bound(scenario, episode, max_iterations=600, cache=tmp_path)
        assert again.iterations == 0 and again.total_reward == second.total_reward


def test_an_episode_key_ignores_the_last_bit_of_a_track_but_not_a_millimetre(scenario, hover_episode):
    # one episode recorded by two versions of the code: the vessel's height 0 against 5.6e-17 m
    def changed(name, by):
        return dc.replace(hover_episode, arrays={**hover_episode.arrays, name: hover_episode.arrays[name] + by})

    noisy = changed("mu_pos", np.array([0.0, 0.0, 5.551115123125783e-17]))
    assert not np.array_equal(noisy.mu_pos, hover_episode.mu_pos)
    assert episode_key(scenario, noisy) == episode_key(scenario, hover_episode)
    moved = changed("eve_pos", 1e-3)
    assert episode_key(scenario, moved) != episode_key(scenario, hover_episode)


def test_a_cached_bound_is_kept_apart_by_scenario_content(scenario, hover_episode, tmp_path):
    heavier = replace_in(scenario, **{"reward.w_secrecy": 0.9, "reward.w_energy": 0.1})
    assert episode_key(scenario, hover_episode) != episode_key(heavier, hover_episode)
    upper_bound(scenario, hover_episode, max_iterations=0, cache=tmp_path)
    upper_bound(heavier, hover_episode, max_iterations=0, cache=tmp_path)
    assert len(list(tmp_path.glob("*.json"))) == 2


def test_episodes_are_bounded_in_one_batch_each_against_its_own_tracks(scenario, hover_episode, random_episode):
    moved = dc.replace(hover_episode, arrays={**hover_episode.arrays, "eve_pos": hover_episode.eve_pos + 30.0})
    together = upper_bounds(scenario, [hover_episode, moved, random_episode], max_iterations=0)
    alone = [upper_bound(scenario, e, max_iterations=0) for e in (hover_episode, moved, random_episode)]
    assert [b.key for b in together] == [b.key for b in alone]
    assert together[0].key != together[1].key  # other Eve tracks: another bound
    for batched, single in zip(together, alone):
        assert batched.total_reward == pytest.approx(single.total_reward, rel=1e-12)
        assert batched.start == single.start


def test_upper_bound_to_dict_is_json_with_units_in_its_keys(bound):
    d = json.loads(json.dumps(bound.to_dict()))
    assert {"total_reward", "total_secrecy_rate", "total_energy_j", "start", "gap", "positions_m", "powers_w",
            "max_constraint_violation", "iterations", "wall_s"} <= set(d)
    assert np.array(d["positions_m"]).shape == (SLOTS + 1, 2, 3)


def test_an_episode_of_another_scenario_is_refused(scenario, random_episode):
    with pytest.raises(ValueError, match="shape"):
        upper_bound(replace_in(scenario, **{"time.slots": SLOTS + 1}), random_episode)
