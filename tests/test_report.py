"""Aggregation of run folders into the report's tables, on synthetic runs with known answers;
the Pareto front and its hypervolume against hand computations."""

import csv
import json
import math
from dataclasses import asdict

import numpy as np
import pytest
from scipy import stats

from marjam.cli import main
from marjam.evaluation import METRICS
from marjam.experiments import RUN_MARKER, Run
from marjam.pareto import hypervolume, pareto_front, reference_point
from marjam.report import (
    load_results,
    mean_ci95,
    pareto_rows,
    summary_rows,
    write_report,
)


def _write_run(root, run, values, curve=()):
    """A finished run folder whose evaluation has `values` as metric means (the rest 0), and whose
    training curve (metrics.jsonl) has one evaluation line per total reward in `curve`."""
    folder = root / run.name
    folder.mkdir(parents=True)
    metrics = {m: {"mean": float(values.get(m, 0.0)), "std": 0.0, "min": 0.0, "max": 0.0} for m in METRICS}
    (folder / RUN_MARKER).write_text(json.dumps({"run": asdict(run), "name": run.name, "train_s": 1.0,
                                                 "eval": {"episodes": 2, "seed": 1000, "metrics": metrics}}))
    lines = [json.dumps({"env_steps": 10 * (i + 1), "eval": {"total_reward": {"mean": reward}}})
             for i, reward in enumerate(curve)]
    (folder / "metrics.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def test_mean_ci95_is_the_t_interval():
    mean, half = mean_ci95([10.0, 20.0, 30.0])
    assert mean == 20.0
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * 10.0 / math.sqrt(3))
    assert half == pytest.approx(24.8414, abs=1e-3)  # 4.302653 * 10 / sqrt(3), by hand
    assert math.isnan(mean_ci95([5.0])[1])


def test_synthetic_runs_aggregate_to_known_means_and_intervals(tmp_path):
    for seed, (secrecy, energy) in enumerate([(10.0, 1000.0), (20.0, 2000.0), (30.0, 3000.0)]):
        _write_run(tmp_path, Run("approach", "sac-cvae", True, None, 100, seed),
                   {"total_secrecy_rate": secrecy, "total_energy_j": energy, "total_reward": -secrecy})
    for seed in range(2):
        _write_run(tmp_path, Run("approach", "greedy", True, None, 0, seed), {"total_secrecy_rate": 7.0 + seed})
    _write_run(tmp_path, Run("approach", "sac-cvae", False, None, 100, 0), {"total_secrecy_rate_unclipped": -3.0})
    (tmp_path / "killed-run").mkdir()  # no run.json: never reported

    rows = summary_rows(load_results(tmp_path))
    by_method = {row["method"]: row for row in rows}
    assert list(by_method) == ["SAC-CVAE", "Greedy", "SAC-CVAE, non-jamming"]
    sac = by_method["SAC-CVAE"]
    assert (sac["seeds"], sac["w_secrecy"], sac["w_energy"], sac["steps"]) == (3, 0.6, 0.4, 100)
    t = stats.t.ppf(0.975, 2) / math.sqrt(3)
    assert sac["total_secrecy_rate_mean"] == pytest.approx(20.0)
    assert sac["total_secrecy_rate_ci95"] == pytest.approx(10.0 * t)
    assert sac["total_energy_j_mean"] == pytest.approx(2000.0)
    assert sac["total_energy_j_ci95"] == pytest.approx(1000.0 * t)
    assert sac["total_reward_mean"] == pytest.approx(-20.0)
    greedy = by_method["Greedy"]
    assert greedy["total_secrecy_rate_mean"] == pytest.approx(7.5)
    assert greedy["total_secrecy_rate_ci95"] == pytest.approx(stats.t.ppf(0.975, 1) * np.std([7, 8], ddof=1) / math.sqrt(2))
    nojam = by_method["SAC-CVAE, non-jamming"]
    assert nojam["total_secrecy_rate_unclipped_mean"] == -3.0 and math.isnan(nojam["total_secrecy_rate_unclipped_ci95"])

    written, skipped = write_report(tmp_path, progress=False)
    with open(written["summary.csv"]) as f:
        table = list(csv.DictReader(f))
    assert float(table[0]["total_secrecy_rate_ci95"]) == pytest.approx(10.0 * t)
    markdown = written["summary.md"].read_text()
    assert f"20.0 ± {10.0 * t:.1f}" in markdown and "2,000 ± 2,484" in markdown
    assert "fig10" in skipped and "needs a method run at two or more reward weightings" in skipped["fig10"]


def test_the_hypervolume_of_a_two_point_front_matches_a_hand_computation():
    # maximise secrecy, minimise energy; reference (0 bit/s/Hz, 300 J).  Point (10, 100) dominates
    # [0, 10] x [100, 300] = 2000, point (20, 200) dominates [0, 20] x [200, 300] = 2000; they share
    # [0, 10] x [200, 300] = 1000: 3000 in all.
    assert hypervolume([[10.0, 100.0], [20.0, 200.0]], [0.0, 300.0]) == pytest.approx(3000.0)
    assert hypervolume([[10.0, 100.0]], [0.0, 300.0]) == pytest.approx(2000.0)
    # a dominated point adds nothing; the front drops it
    assert hypervolume([[10.0, 100.0], [20.0, 200.0], [5.0, 250.0]], [0.0, 300.0]) == pytest.approx(3000.0)
    np.testing.assert_array_equal(pareto_front([[5.0, 250.0], [20.0, 200.0], [10.0, 100.0]]),
                                  [[10.0, 100.0], [20.0, 200.0]])
    np.testing.assert_allclose(reference_point([[10.0, 100.0], [20.0, 200.0]]), [0.0, 220.0])


def test_pareto_rows_share_a_reference_point_per_scenario(tmp_path):
    for w1, secrecy, energy in ((0.4, 10.0, 100.0), (0.8, 20.0, 200.0)):
        _write_run(tmp_path, Run("approach", "sac", True, (w1, 1 - w1), 100, 0),
                   {"total_secrecy_rate": secrecy, "total_energy_j": energy})
    _write_run(tmp_path, Run("approach", "ddpg", True, (0.4, 0.6), 100, 0),
               {"total_secrecy_rate": 30.0, "total_energy_j": 300.0})  # one weighting: no front
    (row,) = pareto_rows(load_results(tmp_path))
    assert row["method"] == "SAC" and row["reference_energy_j"] == pytest.approx(220.0)
    assert row["hypervolume"] == pytest.approx(10 * 120 + 20 * 20 - 10 * 20)
    assert [p["w_secrecy"] for p in row["front"]] == [0.4, 0.8]


def test_the_report_command_refuses_a_folder_without_runs(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no finished runs" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_the_papers_claims_are_checked_by_the_spec_rule(tmp_path):
    from marjam.claims import check_claims

    for seed, (ours, sac, ddpg) in enumerate([(100.0, 50.0, 98.0), (110.0, 55.0, 112.0), (105.0, 52.0, 104.0)]):
        _write_run(tmp_path, Run("approach", "sac-cvae", True, None, 100, seed),
                   {"total_secrecy_rate": ours, "total_energy_j": 1050.0}, curve=[-50.0, 100.0 + seed])
        _write_run(tmp_path, Run("approach", "sac", True, None, 100, seed, predictor=False),
                   {"total_secrecy_rate": sac, "total_energy_j": 1000.0}, curve=[-40.0, 20.0 + seed])
        _write_run(tmp_path, Run("approach", "ddpg", True, None, 100, seed, predictor=False),
                   {"total_secrecy_rate": ddpg, "total_energy_j": 2000.0}, curve=[300.0, 98.0 + seed])
        _write_run(tmp_path, Run("approach", "sac-cvae", False, None, 100, seed),
                   {"total_secrecy_rate_unclipped": -2.0 + seed})
        _write_run(tmp_path, Run("approach", "hover", True, None, 0, seed, predictor=False),
                   {"total_energy_j": 10.0})  # a floor, not one of the paper's methods: no energy claim
    claims = {c["claim"]: c["holds"] for c in check_claims(load_results(tmp_path))}
    assert claims == {"SAC-CVAE above SAC in total secrecy": True,
                      "SAC-CVAE above DDPG in total secrecy": False,  # within 10%: not above
                      "SAC-CVAE's total energy near the best (within 10%)": True,  # 1050 J <= 1.1 x 1000 J
                      "DDPG lowest in total energy (the paper's Figs. 4-5)": False,  # SAC's 1000 J is lower
                      "SAC-CVAE's converged reward above SAC's (Figs. 6-7)": True,  # the last evaluation: 101 vs 21
                      "SAC-CVAE's converged reward above DDPG's (Figs. 6-7)": False,  # 101 vs 99: within 10%
                      "non-jamming total secrecy (unclipped) about 0": True,  # |-1| <= 10% of 105
                      "jamming above non-jamming (SAC-CVAE)": True}


def test_the_methods_are_labelled_by_what_differs_from_their_defaults(tmp_path):
    from marjam.report import default_point, method_label

    assert method_label(Run("approach", "sac", True, None, 100, 0, predictor=False)) == "SAC"
    assert method_label(Run("approach", "sac", True, None, 100, 0, predictor=True)) == "SAC + LSTM"
    assert method_label(Run("approach", "sac-cvae", True, None, 100, 0, predictor=True)) == "SAC-CVAE"
    assert method_label(Run("approach", "sac-cvae", True, None, 100, 0, predictor=False)) == "SAC-CVAE (no LSTM)"
    assert method_label(Run("budget", "sac-cvae", True, None, 100, 0, gamma=0.97, budget_share=False)) == \
        "SAC-CVAE (gamma 0.97) (fair share off)"
    for run in (Run("approach", "sac", True, None, 100, 0, predictor=False),
                Run("approach", "sac", True, None, 100, 0, predictor=True),
                Run("approach", "sac-cvae", True, None, 100, 0, gamma=0.99)):
        _write_run(tmp_path, run, {})
    # the default point holds each algorithm at its own default: SAC without the LSTM, no discount set
    assert [r.method for r in default_point(load_results(tmp_path), "approach")] == ["SAC"]
