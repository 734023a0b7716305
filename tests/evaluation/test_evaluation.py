"""Evaluation (docs/MODEL.md, "Evaluation protocol") and the untrained policies: hover, random, nojam."""

import dataclasses
import json

import numpy as np
import pytest

import marjam
from marjam.evaluation import METRICS, evaluate, format_comparison, format_results
from marjam.policies import POLICIES, HoverPolicy, Policy, RandomPolicy, make_policy
from marjam.scenario import load_scenario
from marjam.sim.simulator import BatchedSimulator

HOVER_W = 79.86 + 88.63  # P(0) = P0 + Pi = 168.49 W (docs/MODEL.md, "UAV energy")
PROTOCOL_METRICS = ["total_reward", "total_secrecy_rate", "min_total_secrecy_rate", "total_secrecy_rate_unclipped",
                  "min_total_secrecy_rate_unclipped", "total_energy_j", "rate_violations", "interference_violations"]


def without_fading(scenario):
    u2v = dataclasses.replace(scenario.channel.u2v, shadowing_std_db=0.0, small_scale_fading=False)
    return dataclasses.replace(scenario, channel=dataclasses.replace(scenario.channel, u2v=u2v))


class Circling(Policy):
    """Deterministic, moving and observation-driven: every UAV circles, the direction turning with the slot."""

    name = "circling"

    def __init__(self, n_uavs):
        self.n_uavs = n_uavs

    def action(self, slot_frac):
        angle = 2 * np.pi * slot_frac + np.arange(self.n_uavs)
        return np.stack([np.cos(angle), np.sin(angle), 0.3 * np.cos(3 * angle), np.sin(angle) * 0.5], axis=-1)

    def act(self, obs_alice, obs_bobs, state):
        return np.stack([self.action(float(f)) for f in obs_alice[:, 0]])  # entry 0 is slot_frac


# --- policies -----------------------------------------------------------------


def test_hover_power_action_spends_the_budget_evenly():
    s = load_scenario("budget")  # 400 mW over 100 slots = 4 mW; 0 + (p + 1) / 2 * 20 mW = 4 mW
    assert HoverPolicy(s).power_action == pytest.approx(-0.6)
    assert HoverPolicy(load_scenario("approach")).power_action == 1.0  # 4 mW is approach's P_max
    flat = dataclasses.replace(s, constraints=dataclasses.replace(s.constraints, p_min_mw=5.0, p_max_mw=5.0))
    assert HoverPolicy(flat).power_action == -1.0
    rich = dataclasses.replace(s, constraints=dataclasses.replace(s.constraints, p_total_mw=5000.0))
    assert HoverPolicy(rich).power_action == 1.0  # 50 mW per slot is above P_max: clipped


def test_hover_transmits_p_total_over_n_each_slot_and_burns_hover_power():
    s = without_fading(load_scenario("approach"))
    sim = BatchedSimulator(s, num_envs=2, seed=1000, autoreset=False)
    policy = HoverPolicy(s)
    obs = sim.reset()
    start = sim.uav_pos.copy()
    for _ in range(sim.slots):
        result = sim.step(policy.act(*obs))
        obs = result.obs_alice, result.obs_bobs, result.state
        np.testing.assert_allclose(sim.uav_power, 0.4 / 100, rtol=1e-9)  # W
        np.testing.assert_allclose(sim.energy_j, HOVER_W * s.time.slot_s, rtol=1e-6)
    np.testing.assert_array_equal(sim.uav_pos, start)
    np.testing.assert_allclose(sim.uav_budget, 0.0, atol=1e-12)

    results = evaluate(s, policy, episodes=2, seed=1000, progress=False)
    for row in results["per_episode"]:
        assert row["total_energy_j"] == pytest.approx(2 * 100 * 168.49, rel=1e-6)


def test_random_policy_is_uniform_in_the_action_box_and_reproducible():
    obs = np.zeros((5, 10), dtype=np.float32)
    a = RandomPolicy(2, seed=3).act(obs, None, None)
    assert a.shape == (5, 2, 4) and a.dtype == np.float64
    assert (a >= -1).all() and (a <= 1).all() and a.std() > 0.3
    np.testing.assert_array_equal(a, RandomPolicy(2, seed=3).act(obs, None, None))
    assert not np.array_equal(a, RandomPolicy(2, seed=4).act(obs, None, None))


def test_registry_builds_each_policy_and_refuses_unknown_names():
    assert {"random", "hover", "nojam"} <= set(POLICIES)
    s = load_scenario("approach")
    policy, run_on = make_policy("hover", s)
    assert isinstance(policy, HoverPolicy) and policy.name == "hover" and run_on is s
    policy, run_on = make_policy("random", "approach", seed=1)
    assert isinstance(policy, RandomPolicy) and policy.n_uavs == 2
    with pytest.raises(KeyError, match="hover, nojam, random"):
        make_policy("greedy-ish", s)


# --- evaluate ------------------------------------------------------------------


def test_evaluation_has_the_spec12_shape_seeds_and_sample_std():
    policy, s = make_policy("random", "approach", seed=7)
    results = evaluate(s, policy, episodes=3, seed=1000, progress=False)
    assert list(results) == ["scenario", "policy", "episodes", "seed", "metrics", "per_episode"]
    assert (results["scenario"], results["policy"], results["episodes"], results["seed"]) == (
        "approach", "random", 3, 1000)
    assert list(results["metrics"]) == PROTOCOL_METRICS == list(METRICS)
    assert [row["seed"] for row in results["per_episode"]] == [1000, 1001, 1002]
    for name, summary in results["metrics"].items():
        values = np.array([row[name] for row in results["per_episode"]], dtype=float)
        assert list(summary) == ["mean", "std", "min", "max"]
        assert all(type(v) is float for v in summary.values())
        assert summary["mean"] == pytest.approx(values.mean())
        assert summary["std"] == pytest.approx(values.std(ddof=1))
        assert (summary["min"], summary["max"]) == (values.min(), values.max())
    assert all(type(row["rate_violations"]) is int for row in results["per_episode"])
    assert results["metrics"]["total_secrecy_rate"]["std"] > 0  # the three episodes differ
    assert json.loads(json.dumps(results, allow_nan=False)) == results


def test_one_episode_has_zero_std():
    results = evaluate("approach", HoverPolicy("approach"), episodes=1, seed=5, progress=False)
    assert results["per_episode"][0]["seed"] == 5
    assert all(summary["std"] == 0.0 for summary in results["metrics"].values())


def test_episode_totals_are_the_sums_of_a_pettingzoo_loop_with_the_same_seed():
    s = load_scenario("approach")  # fading and shadowing on: the random streams must line up
    policy = Circling(2)
    results = evaluate(s, policy, episodes=3, seed=1000, progress=False)
    for k, row in enumerate(results["per_episode"]):
        env = marjam.parallel_env(s, seed=1000 + k)
        observations, _ = env.reset(seed=1000 + k)
        sums = dict.fromkeys(["reward", "secrecy", "secrecy_unclipped", "energy", "rate", "interference"], 0.0)
        per_eve, per_eve_unclipped = np.zeros(s.n_eves), np.zeros(s.n_eves)
        while env.agents:
            action = policy.action(float(observations["alice"][0]))
            observations, _, _, _, infos = env.step(dict(zip(env.possible_agents, action)))
            info = infos["alice"]
            sums["reward"] += info["reward"]
            sums["secrecy"] += info["secrecy_rate"]
            sums["secrecy_unclipped"] += info["secrecy_rate_unclipped"]
            sums["energy"] += sum(info["energy_j"].values())
            sums["rate"] += info["violations"]["rate"]
            sums["interference"] += info["violations"]["interference"]
            per_eve += info["secrecy_rate_per_eve"]
            per_eve_unclipped += info["rate_mu"] - np.array(info["rate_eve"])
        assert row["total_reward"] == pytest.approx(sums["reward"], rel=1e-9)
        assert row["total_secrecy_rate"] == pytest.approx(sums["secrecy"], rel=1e-9)
        assert row["total_secrecy_rate_unclipped"] == pytest.approx(sums["secrecy_unclipped"], rel=1e-9)
        assert row["min_total_secrecy_rate"] == pytest.approx(per_eve.min(), rel=1e-9)
        assert row["min_total_secrecy_rate_unclipped"] == pytest.approx(per_eve_unclipped.min(), rel=1e-9)
        assert row["total_energy_j"] == pytest.approx(sums["energy"], rel=1e-9)
        assert (row["rate_violations"], row["interference_violations"]) == (sums["rate"], sums["interference"])
    assert results["metrics"]["total_energy_j"]["mean"] != pytest.approx(2 * 100 * 168.49, rel=0.01)  # it flew


def test_nojam_counts_no_jammer_and_its_unclipped_secrecy_goes_negative():
    policy, s = make_policy("nojam", "approach")
    assert not s.jamming and s.n_jammers == 0 and policy.name == "nojam" and policy.n_uavs == 1
    results = evaluate(s, policy, episodes=2, seed=1000, progress=False)
    for row in results["per_episode"]:
        assert row["total_energy_j"] == pytest.approx(100 * 168.49, rel=1e-6)  # Alice alone
        assert row["interference_violations"] == 0
        # Without a jammer the Eve hears Alice better than the vessel does (docs/MODEL.md, "Channels and rates": C_s = 0, unclipped < 0).
        assert row["total_secrecy_rate"] == 0.0  # clipped at 0 in every slot
        assert row["total_secrecy_rate_unclipped"] < 0.0
        assert row["min_total_secrecy_rate_unclipped"] < 0.0


def test_sum_of_minima_never_exceeds_minimum_of_sums_and_equals_it_for_one_eve():
    # total_secrecy_rate = sum_n min_m c[n, m] <= min_m sum_n c[n, m] = min_total_secrecy_rate.
    extended = evaluate("extended", RandomPolicy(4, seed=0), episodes=2, seed=1000, progress=False)
    for row in extended["per_episode"]:
        assert row["total_secrecy_rate"] <= row["min_total_secrecy_rate"] + 1e-9
        assert row["total_secrecy_rate_unclipped"] <= row["min_total_secrecy_rate_unclipped"] + 1e-9
    one_eve = evaluate("approach", RandomPolicy(2, seed=0), episodes=2, seed=1000, progress=False)
    for row in one_eve["per_episode"]:
        assert row["min_total_secrecy_rate"] == pytest.approx(row["total_secrecy_rate"], rel=1e-12)
        assert row["min_total_secrecy_rate_unclipped"] == pytest.approx(row["total_secrecy_rate_unclipped"],
                                                                        rel=1e-12)


def test_evaluate_refuses_zero_episodes():
    with pytest.raises(ValueError, match="at least 1"):
        evaluate("approach", HoverPolicy("approach"), episodes=0, progress=False)


def test_table_shows_mean_and_std_with_units():
    results = evaluate("approach", HoverPolicy("approach"), episodes=2, seed=1000, progress=False)
    table = format_results(results)
    assert "scenario approach, policy hover: 2 episodes (seeds 1000-1001)" in table
    energy = next(line for line in table.splitlines() if "energy" in line)
    assert "33,698.00 ± 0.00 J" in energy  # 2 UAVs x 100 slots x 168.49 W x 1 s
    secrecy = next(line for line in table.splitlines() if line.strip().startswith("total secrecy rate "))
    assert secrecy.count("bit/s/Hz") == 3
    assert "0 slots" in next(line for line in table.splitlines() if "interference violations" in line)


def test_one_episode_shows_its_values_alone_and_one_eve_no_minimum_over_eves():
    table = format_results(evaluate("approach", HoverPolicy("approach"), episodes=1, seed=1000, progress=False))
    assert "1 episode (seed 1000)" in table and "±" not in table and "  metric " in table and " value" in table
    assert "33,698.00 J" in table and "over Eves" not in table and "min total secrecy" not in table
    comparison = format_comparison([evaluate("approach", HoverPolicy("approach"), episodes=2, progress=False)] * 2)
    assert "min total secrecy" not in comparison


def test_several_eves_show_the_minimum_over_eves_and_why_it_can_exceed_the_total():
    results = evaluate("extended", HoverPolicy("extended"), episodes=2, seed=1000, progress=False)
    for text in (format_results(results), format_comparison([results, results])):
        assert "min total secrecy rate" in text
        assert "the total secrecy rate sums each slot's smallest, so it can be the lower" in text


def test_greedy_takes_the_best_candidate_and_the_slot_then_gives_exactly_its_reward():
    import marjam
    from marjam.policies import make_policy

    policy, scenario = make_policy("greedy", "approach", seed=0, candidates=16)
    sim = marjam.BatchedSimulator(scenario, 3, seed=1000, autoreset=False)
    policy.bind(sim)
    obs = sim.reset()
    rng = np.random.default_rng(1)
    for _ in range(20):
        actions = policy.act(*obs)
        best = policy.last_candidate_rewards.max(axis=1)
        uniform_pick = policy.last_candidate_rewards[np.arange(3), rng.integers(0, 16, 3)]
        sim.step(actions)
        np.testing.assert_array_equal(sim.reward, best)  # the clones saw this slot's very draws
        assert np.all(sim.reward >= uniform_pick)
        obs = sim.obs_alice, sim.obs_bobs, sim.state


def test_greedy_is_above_random_and_spends_a_binding_budget_early():
    from marjam.evaluation import evaluate, is_above
    from marjam.policies import make_policy

    def run(policy, scenario):
        return evaluate(*reversed(make_policy(policy, scenario, seed=1000, **(
            {"candidates": 16} if policy == "greedy" else {}))), episodes=3, progress=False)

    greedy, random = run("greedy", "approach"), run("random", "approach")
    assert is_above(greedy, random, "total_secrecy_rate") and is_above(greedy, random, "total_reward")
    assert greedy["metrics"]["rate_violations"]["mean"] == 0  # at 4 mW the budget cannot run out
    # myopic by design: where the budget binds, full power early, then silence and the rate penalty
    assert run("greedy", "budget")["metrics"]["rate_violations"]["mean"] > 50


def test_the_heuristic_chases_the_last_seen_eve_and_flies_alice_to_the_vessel():
    from marjam.policies import HeuristicPolicy

    env = marjam.parallel_env("approach", seed=0)
    policy = HeuristicPolicy(env.scenario)
    observations, infos = env.reset(seed=0)
    start = infos["alice"]["positions"]
    total = 0.0
    while env.agents:
        state = env.state()
        action = policy.act(observations["alice"][None], observations["bob_0"][None, None], state[None])[0]
        observations, rewards, _, _, infos = env.step({"alice": action[0], "bob_0": action[1]})
        total += rewards["alice"]
        assert infos["alice"]["power_w"]["bob_0"] == pytest.approx(0.2e-3)  # whispers at 0.2 mW
        assert infos["alice"]["power_w"]["alice"] == pytest.approx(4e-3)  # 400 mW over 100 slots
    end = infos["alice"]["positions"]
    gap = lambda p, a, b: np.linalg.norm(np.subtract(p[a], p[b])[:2])  # noqa: E731
    # the Eve heads for the vessel and leaves the jammer's box (y >= 400 m): the jammer waits at the
    # box's edge nearest to it
    assert end["bob_0"][1] == 400.0 and abs(end["bob_0"][0] - end["eve_0"][0]) < 10.0
    assert gap(end, "alice", "mu") < gap(start, "alice", "mu")
    assert total == pytest.approx(182.873, abs=1e-3)  # examples/quickstart.py's episode, the same controller
