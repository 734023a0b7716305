"""The batched simulator and the slot step of docs/MODEL.md, "One step, in order", seen through the environment."""

import dataclasses as dc
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import replace_in, spec3_geometry

import marjam
from marjam.physics.energy import propulsion_power_w
from marjam.scenario import Box, load_scenario

HOLD = np.array([0.0, 0.0, 0.0, 0.0])  # no move, 10 mW (half of P_max = 20 mW)


def step_all(env, action):
    return env.step({a: np.asarray(action, dtype=np.float32) for a in env.agents})


def test_rates_and_secrecy_at_the_spec3_geometry_match_the_hand_computation():
    env = marjam.parallel_env(spec3_geometry(), seed=0)
    env.reset()
    info = step_all(env, HOLD)[4]["alice"]
    assert info["positions"]["mu"] == pytest.approx([150.0, 300.0, 0.0])
    assert info["rate_mu"] == pytest.approx(1.620, abs=5e-4)
    assert info["rate_eve"][0] == pytest.approx(0.00439, abs=5e-6)
    assert info["secrecy_rate"] == pytest.approx(1.616, abs=5e-4)
    assert info["interference_dbm"] == pytest.approx(-81.66, abs=0.005)


def test_a_silent_jammer_leaves_eve_ahead_of_the_mu():
    env = marjam.parallel_env(spec3_geometry(), seed=0)
    env.reset()
    info = env.step({"alice": HOLD, "bob_0": np.array([0.0, 0.0, 0.0, -1.0])})[4]["alice"]
    assert info["rate_mu"] == pytest.approx(9.477, abs=5e-4)
    assert info["rate_eve"][0] == pytest.approx(12.216, abs=5e-4)
    assert info["secrecy_rate"] == 0.0
    assert info["secrecy_rate_unclipped"] == pytest.approx(-2.74, abs=5e-3)


def test_without_jamming_the_jammers_are_absent_and_secrecy_is_zero():
    env = marjam.parallel_env(spec3_geometry(jamming=False), seed=0)
    env.reset()
    assert env.possible_agents == ["alice"]
    info = step_all(env, HOLD)[4]["alice"]
    assert set(info["energy_j"]) == set(info["power_w"]) == {"alice"}
    assert info["interference_w"] == 0.0
    assert info["secrecy_rate"] == 0.0
    assert info["secrecy_rate_unclipped"] == pytest.approx(-2.74, abs=5e-3)


def test_jamming_on_gives_positive_secrecy_where_jamming_off_gives_none():
    on, off = marjam.parallel_env(spec3_geometry(True)), marjam.parallel_env(spec3_geometry(False))
    on.reset(seed=0), off.reset(seed=0)
    assert step_all(on, HOLD)[4]["alice"]["secrecy_rate"] > 1.0
    assert step_all(off, HOLD)[4]["alice"]["secrecy_rate"] == 0.0


def test_a_uav_asked_to_leave_its_box_stays_on_its_boundary():
    env = marjam.parallel_env("approach", seed=3)
    env.reset()
    for _ in range(15):
        infos = step_all(env, [1.0, -1.0, 1.0, 0.0])[4]
    alice = infos["alice"]["positions"]["alice"]
    assert alice == pytest.approx([200.0, 100.0, 70.0])  # Alice's box: [100, 100, 50] - [200, 200, 70]


def test_power_never_exceeds_the_remaining_budget_over_an_episode():
    s = replace_in(load_scenario("budget"), **{"constraints.p_total_mw": 410.0})  # P_max 20 mW: it binds
    env = marjam.parallel_env(s, seed=0)
    env.reset()
    powers = []
    while env.agents:
        info = step_all(env, [0.0, 0.0, 0.0, 1.0])[4]["alice"]
        powers.append(info["power_w"]["alice"])
        assert info["budget_left_w"]["alice"] >= 0.0
    powers = np.array(powers)
    np.testing.assert_allclose(powers[:20], 0.02)  # P_max = 20 mW for 20 slots ...
    assert powers[20] == pytest.approx(0.01)  # ... then what is left of 410 mW ...
    assert np.all(powers[21:] == 0.0)  # ... then silence
    assert powers.sum() <= 0.410 + 1e-12


def test_interference_above_i0_is_flagged_and_penalised():
    near_mu = Box(min=(140.0, 290.0, 50.0), max=(160.0, 310.0, 70.0))
    s = replace_in(spec3_geometry(), **{"vessel.bank_size": 1})
    s = dc.replace(s, bobs=(dc.replace(s.bobs[0], box=near_mu, start=(150.0, 300.0, 50.0)),))
    env = marjam.parallel_env(s, seed=0)
    env.reset()
    info = env.step({"alice": HOLD, "bob_0": np.array([0.0, 0.0, 0.0, 1.0])})[4]["alice"]
    # 20 mW (13.01 dBm) + 8 dBi - (15 log10(50 / 2600) + 116.7 = 90.96) dB = -69.95 dBm > I_0 = -74 dBm
    assert info["interference_dbm"] == pytest.approx(-69.95, abs=0.005)
    assert info["violations"]["interference"]
    assert info["reward_terms"]["interference_penalty"] == pytest.approx(-(info["interference_dbm"] + 74.0))
    quiet = marjam.parallel_env(s, seed=0)
    quiet.reset()
    info = quiet.step({"alice": HOLD, "bob_0": np.array([0.0, 0.0, 0.0, -1.0])})[4]["alice"]
    assert not info["violations"]["interference"] and info["reward_terms"]["interference_penalty"] == 0.0


def test_a_silent_alice_violates_the_rate_constraint_and_pays_its_penalty():
    env = marjam.parallel_env(spec3_geometry(), seed=0)
    env.reset()
    info = env.step({"alice": np.array([0.0, 0.0, 0.0, -1.0]), "bob_0": HOLD})[4]["alice"]
    assert info["violations"]["rate"]
    assert info["reward_terms"]["rate_penalty"] == pytest.approx(-10.0)  # mu3 * (R_min - 0) / R_min


def test_reward_is_exactly_the_sum_of_its_terms():
    env = marjam.parallel_env("approach", seed=5)
    env.reset()
    rng = np.random.default_rng(0)
    while env.agents:
        _, rewards, _, _, infos = env.step({a: rng.uniform(-1, 1, 4) for a in env.agents})
        info = infos["alice"]
        assert rewards["alice"] == rewards["bob_0"] == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)
        expected_energy = -0.4 * 1e-3 * sum(info["energy_j"].values())
        assert info["reward_terms"]["energy"] == pytest.approx(expected_energy)
        assert info["reward_terms"]["secrecy"] == pytest.approx(0.6 * info["secrecy_rate"])


def test_episode_energy_telescopes_into_propulsion_plus_kinetic_and_potential_end_terms():
    s = load_scenario("approach")
    prop = s.uav.propulsion
    params = (prop.blade_profile_w, prop.induced_w, prop.tip_speed_mps, prop.induced_velocity_mps,
              prop.fuselage_drag_ratio, prop.air_density_kgpm3, prop.rotor_solidity, prop.rotor_area_m2)
    env = marjam.parallel_env(s, seed=11)
    _, infos = env.reset()
    rng = np.random.default_rng(1)
    path = [np.array(infos["alice"]["positions"]["alice"])]
    energy = 0.0
    while env.agents:
        info = env.step({a: rng.uniform(-1, 1, 4) for a in env.agents})[4]["alice"]
        path.append(np.array(info["positions"]["alice"]))
        energy += info["energy_j"]["alice"]
    path = np.array(path)
    flown = np.diff(path, axis=0)  # slot_s = 1 s, so displacements are speeds
    v_h = np.hypot(flown[:, 0], flown[:, 1])
    v_f_end = np.linalg.norm(flown[-1])
    expected = (propulsion_power_w(v_h, *params).sum() + 0.5 * 2.0 * v_f_end ** 2
                + 2.0 * 9.81 * (path[-1, 2] - path[0, 2]))
    assert energy == pytest.approx(expected, rel=1e-9)


def test_eves_keep_their_band_their_area_and_their_distance_from_alice():
    s = load_scenario("extended")
    sim = marjam.BatchedSimulator(s, 16, seed=0, autoreset=False)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(s.time.slots):
        sim.step(rng.uniform(-1, 1, (16, sim.n_uavs, 4)))
        for m, eve in enumerate(s.eves):
            pos = sim.eve_pos[:, m]
            assert np.all((pos[:, 2] >= eve.altitude_m[0]) & (pos[:, 2] <= eve.altitude_m[1]))
            assert np.all((pos[:, :2] >= eve.area.min) & (pos[:, :2] <= eve.area.max))
            distance = np.linalg.norm(pos - sim.uav_pos[:, 0], axis=1)
            assert np.all(distance >= s.constraints.eve_min_distance_to_alice_m - 1e-9)


def test_an_approaching_eve_closes_in_on_the_mu_and_a_retreating_one_moves_away():
    def distance_to_mu_after_episode(name):
        sim = marjam.BatchedSimulator(name, 8, seed=0, autoreset=False)
        sim.reset()
        start = np.linalg.norm(sim.eve_pos[:, 0] - sim.mu_position(), axis=1)
        for _ in range(sim.slots):
            sim.step(np.zeros((8, sim.n_uavs, 4)))
        return np.linalg.norm(sim.eve_pos[:, 0] - sim.mu_position(), axis=1) - start

    assert np.all(distance_to_mu_after_episode("approach") < -50.0)  # 1.5 m/s for 100 s, less wandering
    assert np.all(distance_to_mu_after_episode("retreat") > 50.0)


def test_eve_observations_follow_the_detection_rule():
    s = replace_in(load_scenario("approach"), **{"observation.eve_detect_prob": 0.3})
    sim = marjam.BatchedSimulator(s, 64, seed=0, autoreset=False)
    sim.reset()
    seen = []
    for _ in range(s.time.slots):
        sim.step(np.zeros((64, 2, 4)))
        last = sim.eve_hist[:, 0, -1]
        seen.append(last[:, 3].copy())
        observed = last[:, 3] == 1.0
        error = np.abs(last[observed, :3] - sim.eve_pos[observed, 0])
        assert np.all(error < 6.0)  # 1 m noise per axis
        assert np.all(last[~observed] == 0.0)
    assert np.mean(seen) == pytest.approx(0.3, abs=0.03)


def test_same_seed_and_actions_give_the_same_trajectory_and_different_seeds_differ():
    def run(seed):
        sim = marjam.BatchedSimulator("random_walk", 2, seed=seed)
        sim.reset()
        rng = np.random.default_rng(42)
        out = []
        for _ in range(50):
            sim.step(rng.uniform(-1, 1, (2, 2, 4)))
            out.append(np.concatenate([sim.reward, sim.eve_pos.ravel(), sim.state.ravel()]))
        return np.array(out)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.allclose(run(7), run(8))


def test_batched_copy_i_matches_a_single_environment_seeded_s_plus_i_across_episodes():
    s = replace_in(load_scenario("extended"), **{"time.slots": 30})
    B, seed, steps = 3, 100, 75  # crosses two automatic resets
    sim = marjam.BatchedSimulator(s, B, seed=seed)
    sim.reset()
    envs = [marjam.parallel_env(s) for _ in range(B)]
    for i, e in enumerate(envs):
        obs, _ = e.reset(seed=seed + i)
        np.testing.assert_array_equal(obs["alice"], sim.obs_alice[i])
    rng = np.random.default_rng(0)
    for t in range(steps):
        actions = rng.uniform(-1.2, 1.2, (B, sim.n_uavs, 4))
        result = sim.step(actions)
        for i, e in enumerate(envs):
            obs, rewards, _, truncations, infos = e.step(dict(zip(e.possible_agents, actions[i])))
            info = sim.info(i) if not result.truncated[i] else None
            assert rewards["alice"] == pytest.approx(sim.reward[i], rel=1e-6, abs=1e-12)
            assert infos["alice"]["secrecy_rate"] == pytest.approx(sim.secrecy[i], rel=1e-6, abs=1e-12)
            assert truncations["alice"] == bool(result.truncated[i])
            if result.truncated[i]:
                np.testing.assert_allclose(obs["bob_1"], result.final_obs_bobs[i, 1], rtol=1e-6)
                np.testing.assert_allclose(e.state(), result.final_state[i], rtol=1e-6)
                obs, _ = e.reset()
            else:
                for name, position in info["positions"].items():
                    assert infos["alice"]["positions"][name] == pytest.approx(position, rel=1e-6)
            np.testing.assert_allclose(obs["alice"], sim.obs_alice[i], rtol=1e-6)
            np.testing.assert_allclose(obs["bob_2"], sim.obs_bobs[i, 2], rtol=1e-6)


def test_a_clone_sees_the_same_draws_and_leaves_the_original_untouched():
    sim = marjam.BatchedSimulator("approach", 4, seed=0)
    reference = marjam.BatchedSimulator("approach", 4, seed=0)
    sim.reset(), reference.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, (4, 2, 4))
        sim.step(a), reference.step(a)
    action = rng.uniform(-1, 1, (4, 2, 4))
    clones = sim.clone(index=2, copies=3)
    clones.step(np.repeat(action[2:3], 3, axis=0))
    sim.step(action)
    reference.step(action)
    np.testing.assert_array_equal(clones.reward, np.full(3, sim.reward[2]))
    np.testing.assert_array_equal(sim.state, reference.state)
    for _ in range(100):  # through the next reset, whose draws come from the copied generators
        a = rng.uniform(-1, 1, (4, 2, 4))
        sim.step(a), reference.step(a)
    np.testing.assert_array_equal(sim.state, reference.state)


def test_a_non_finite_action_raises_naming_the_agent_and_changes_nothing():
    env = marjam.parallel_env("approach", seed=0)
    reference = marjam.parallel_env("approach", seed=0)
    env.reset(), reference.reset()
    state = env.state()
    with pytest.raises(ValueError, match="bob_0"):
        env.step({"alice": HOLD, "bob_0": np.array([0.0, np.nan, 0.0, 0.0])})
    with pytest.raises(ValueError, match="alice"):
        env.step({"alice": np.array([np.inf, 0.0, 0.0, 0.0]), "bob_0": HOLD})
    np.testing.assert_array_equal(env.state(), state)
    a = {"alice": np.array([0.3, 0.2, -0.1, 0.5]), "bob_0": np.array([-0.3, 0.9, 0.1, 0.0])}
    assert env.step(a)[1] == reference.step(a)[1]


def test_out_of_range_actions_are_clipped():
    one, two = marjam.parallel_env("approach", seed=0), marjam.parallel_env("approach", seed=0)
    one.reset(), two.reset()
    big = one.step({"alice": np.array([5.0, -5.0, 9.0, 3.0]), "bob_0": np.array([-2.0, 0.0, 0.0, -7.0])})
    clipped = two.step({"alice": np.array([1.0, -1.0, 1.0, 1.0]), "bob_0": np.array([-1.0, 0.0, 0.0, -1.0])})
    assert big[4]["alice"] == clipped[4]["alice"]


def test_vessel_bank_zero_integrates_every_episode_and_stays_reproducible():
    s = replace_in(load_scenario("approach"), **{"vessel.bank_size": 0, "time.slots": 10})
    one = marjam.BatchedSimulator(s, 3, seed=4, autoreset=False)
    two = marjam.BatchedSimulator(s, 3, seed=4, autoreset=False)
    one.reset(), two.reset()
    np.testing.assert_array_equal(one.vessel_row(), two.vessel_row())
    for _ in range(10):
        one.step(np.zeros((3, 2, 4)))
    assert not np.allclose(one.vessel_row()[0], one.vessel_row()[1])


def _expected_entry(name, sim, s, b, agent):
    """The value `marjam.sim.layout` says the entry `name` of copy b's vector holds (agent: the
    observation's owner, None for the state), read from the simulator's own arrays."""
    from marjam.sim.layout import (
        INTERFERENCE_EXCESS_OBS_DB,
        MAX_RATE_OBS,
        MAX_SPEED_OBS,
        world_bounds,
    )

    low, high = world_bounds(s)
    agents, row = sim.agents, sim.vessel_row()[b]
    c = s.constraints
    head, _, field = name.rpartition(".")
    axis = {"x_m": 0, "y_m": 1, "z_m": 2}
    if name == "slot_frac":
        return sim.slot[b] / s.time.slots
    if head == "mu":
        if field in axis:
            return np.clip(row[axis[field]], low[axis[field]], high[axis[field]])
        column = {"vx_mps": 12, "vy_mps": 13, "vz_mps": 14, "roll_rad": 3, "pitch_rad": 4, "yaw_rad": 5,
                  "u_mps": 6, "v_mps": 7, "w_mps": 8, "p_rps": 9, "q_rps": 10, "r_rps": 11}[field]
        return row[column] if field.endswith("_rad") else np.clip(row[column], -MAX_SPEED_OBS, MAX_SPEED_OBS)
    if head.startswith("eve_"):
        eve, k = head.split(".hist[")
        entry = ("x_m", "y_m", "z_m", "mask").index(field)
        return sim.eve_hist[b, int(eve[4:]), int(k[:-1]), entry]
    if head == "feedback":
        if field == "rate_mu":
            return min(sim.last_rate_mu[b], MAX_RATE_OBS)
        excess = 10.0 * np.log10(max(sim.last_interference_w[b], 1e-300) / (10.0 ** ((c.interference_max_dbm - 30.0) / 10.0)))
        return np.clip(excess, -INTERFERENCE_EXCESS_OBS_DB, INTERFERENCE_EXCESS_OBS_DB)
    u = agents.index(agent if head == "self" else head)
    if field in axis:
        return sim.uav_pos[b, u, axis[field]]
    if field == "budget_frac":
        return min(sim.uav_budget[b, u] / (c.p_total_mw * 1e-3), 1.0)
    return min(sim.uav_power[b, u] / (c.p_max_mw * 1e-3), 1.0)  # power_frac


def test_every_observation_and_state_entry_holds_what_its_layout_name_says():
    from marjam.sim.layout import observation_layout, state_layout

    s = load_scenario("extended")  # 4 UAVs, 3 Eves: every block of the layout repeats
    sim = marjam.BatchedSimulator(s, 2, seed=3)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(13):
        sim.step(rng.uniform(-1, 1, (2, sim.n_uavs, 4)))
    assert sim.eve_hist[..., 3].any() and (sim.last_interference_w > 0).all()  # histories and feedback are live
    for b in range(2):
        for u, agent in enumerate(sim.agents):
            layout = observation_layout(s, agent)
            vector = sim.obs_alice[b] if agent == "alice" else sim.obs_bobs[b, u - 1]
            assert len(layout) == len(vector)
            for name, value in zip(layout.names, vector):
                assert value == np.float32(_expected_entry(name, sim, s, b, agent)), (agent, name)
        layout = state_layout(s)
        assert len(layout) == sim.state.shape[1]
        for name, value in zip(layout.names, sim.state[b]):
            assert value == np.float32(_expected_entry(name, sim, s, b, None)), name



def test_the_kernels_arrays_are_written_into_not_rebound():
    sim = marjam.BatchedSimulator("approach", 2, seed=0)
    with pytest.raises(AttributeError, match="write into it"):
        sim.uav_pos = np.zeros((2, 2, 3))
    sim.reset()
    assert sim.uav_pos is sim._state.uav_pos and sim.obs is sim._vectors.obs  # what the kernels write


@pytest.mark.parametrize("scenario", ["approach", "extended"])
def test_the_threaded_and_serial_kernels_step_the_same_numbers(scenario):
    threaded, serial = (marjam.BatchedSimulator(scenario, 32, seed=5, parallel=p) for p in (True, False))
    assert threaded._step_kernel is not serial._step_kernel
    threaded.reset()
    serial.reset()
    rng = np.random.default_rng(0)
    for _ in range(120):  # past an episode's end: the resets and draws too
        action = rng.uniform(-1, 1, (32, threaded.n_uavs, 4))
        a, b = threaded.step(action), serial.step(action)
        for field in ("obs_alice", "obs_bobs", "state", "reward", "final_state"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_a_threaded_step_leaves_torch_on_the_threads_it_was_given():
    """numba's OpenMP layer set the OpenMP thread count torch's MKL reads: a trainer on one torch
    thread ran its updates on two after the predictor's threaded window collection.  In a fresh
    process, so that numba's layer is chosen here, with two numba threads even on one core."""
    script = ("import numpy as np, torch\n"
              "torch.set_num_threads(1)\n"
              "torch.get_num_threads()\n"  # as the predictor's fitting asks: the OpenMP state is then set up
              "import marjam\n"
              "sim = marjam.BatchedSimulator('approach', 64, seed=0, parallel=True)\n"
              "sim.reset()\n"
              "sim.step(np.zeros((64, sim.n_uavs, 4)))\n"
              "print(torch.get_num_threads())\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"} | {"NUMBA_NUM_THREADS": "2"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "1"
