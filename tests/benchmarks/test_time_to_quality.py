"""The time-to-quality benchmark's reading of its records: when a threshold is first reached, and
the median and range over seeds with seeds that never reached it."""

import importlib.util
from pathlib import Path

spec = importlib.util.spec_from_file_location("time_to_quality",
                                              Path(__file__).parents[2] / "benchmarks" / "time_to_quality.py")
ttq = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ttq)


def _record(*points):
    return {"curve": [{"env_steps": 1000 * (i + 1), "wall_s": wall, "eval_s": eval_s, "total_reward": reward}
                      for i, (wall, eval_s, reward) in enumerate(points)]}


def test_a_threshold_is_reached_at_the_first_evaluation_at_or_above_it():
    record = _record((30.0, 1.0, 100.0), (60.0, 2.0, 170.0), (90.0, 3.0, 160.0), (120.0, 4.0, 200.0))
    assert ttq.first_reach(record, 165.0) == 60.0
    assert ttq.first_reach(record, 165.0, evaluations=False) == 58.0
    assert ttq.first_reach(record, 170.0) == 60.0  # "at least" the threshold
    assert ttq.first_reach(record, 250.0) is None


def test_the_median_counts_seeds_that_never_reached_it_as_slower_than_any():
    assert ttq._cell([60.0, 120.0, 90.0], 900) == "1.5 (1.0 to 2.0)"
    assert ttq._cell([60.0, None, 90.0], 900) == "1.5 (1.0 to >15)"
    assert ttq._cell([60.0, None, None], 900) == "not reached (1/3)"


def test_the_thresholds_are_hover_greedy_and_the_bound_shares_lowest_first():
    limits = {"hover_validation": 38.0, "greedy_validation": 165.0, "upper_bound_test": 280.0}
    assert [name for name, _ in ttq.levels(limits)] == ["hover", "greedy", "80% of bound", "90% of bound"]
    assert ttq.levels(limits)[-1][1] == 252.0
    assert [name for name, _ in ttq.levels({"hover_validation": -10.0, "greedy_validation": 32.0})] == \
        ["hover", "greedy"]


def test_the_env_steps_at_a_threshold_and_the_runs_speed_come_from_its_curve():
    record = _record((30.0, 1.0, 100.0), (60.0, 2.0, 170.0), (80.0, 3.0, 160.0))
    assert ttq.steps_at(record, 165.0) == 2000
    assert ttq.steps_at(record, 250.0) is None
    assert ttq.steps_per_s(record) == 3000 / 80.0


def test_a_subjects_own_fields_go_over_its_preset_and_the_defaults():
    defaults, defaults_algo = ttq.marjam_settings(ttq.SUBJECTS["sac-cvae"], 3, "approach")
    paper, paper_algo = ttq.marjam_settings(ttq.SUBJECTS["sac-cvae-paper"], 3, "approach")
    candidate, candidate_algo = ttq.marjam_settings(ttq.SUBJECTS["sac-cvae-b128"], 3, "approach")
    assert (defaults.updates_per_step, defaults.envs, defaults_algo.batch_size) == (None, None, 256)  # the pace's
    assert (paper.updates_per_step, paper.envs, paper_algo.batch_size, paper_algo.lr) == (1.0, 8, 128, 3e-4)
    # the candidate: the paper's update, the defaults' copies
    assert (candidate.updates_per_step, candidate.envs, candidate_algo.batch_size) == (1.0, None, 128)
    assert (candidate.seed, candidate.eval_every, candidate.final_policy) == (3, 1000, defaults.final_policy)
