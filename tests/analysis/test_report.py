"""Aggregation of run folders into the report's tables, on synthetic runs with known answers;
the Pareto front and its hypervolume against hand computations."""

import csv
import dataclasses
import json
import math
from dataclasses import asdict

import numpy as np
import pytest
from scipy import stats

from marjam.analysis.pareto import hypervolume, pareto_front, reference_point
from marjam.analysis.report import pareto_rows, summary_rows, write_report
from marjam.analysis.results import BOUND_SOLVER_VERSION, load_results, mean_ci95
from marjam.cli import main
from marjam.evaluation import METRICS
from marjam.experiments import RUN_MARKER, Run
from marjam.files import write_json
from marjam.scenario import load_scenario
from marjam.tables import table


def _write_run(root, run, values, curve=(), train_s=1.0, folder_name=None, **recorded):
    """A finished run folder whose evaluation has `values` as metric means (the rest 0), and whose
    training curve (metrics.jsonl) has one evaluation line per total reward in `curve`."""
    folder = root / (folder_name or run.name)
    folder.mkdir(parents=True)
    metrics = {m: {"mean": float(values.get(m, 0.0)), "std": 0.0, "min": 0.0, "max": 0.0} for m in METRICS}
    write_json(folder / RUN_MARKER, {"run": asdict(run), "name": run.name, "train_s": train_s, **recorded,
                                     "eval": {"episodes": 2, "seed": 1000, "metrics": metrics}})
    lines = [json.dumps({"env_steps": 10 * (i + 1), "eval": {"total_reward": {"mean": reward}}})
             for i, reward in enumerate(curve)]
    (folder / "metrics.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def test_one_renderer_lays_out_the_reports_markdown_and_the_clis_aligned_text():
    header, rows = ["method", "reward", "energy"], [["SAC", "1.5", "30 J"], ["SAC-CVAE", "-12.25", 7]]
    assert table(header, rows, "markdown") == ("| method | reward | energy |\n|---|---|---|\n"
                                               "| SAC | 1.5 | 30 J |\n| SAC-CVAE | -12.25 | 7 |\n")
    assert table(header, rows, indent="  ").splitlines() == [
        "  method    reward  energy",
        "  --------  ------  ------",
        "  SAC          1.5    30 J",
        "  SAC-CVAE  -12.25       7"]
    with pytest.raises(ValueError, match="text, markdown"):
        table(header, rows, "html")


def test_mean_ci95_is_the_t_interval():
    mean, half = mean_ci95([10.0, 20.0, 30.0])
    assert mean == 20.0
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * 10.0 / math.sqrt(3))
    assert half == pytest.approx(24.8414, abs=1e-3)  # 4.302653 * 10 / sqrt(3), by hand
    assert math.isnan(mean_ci95([5.0])[1])


def test_synthetic_runs_aggregate_to_known_means_and_intervals(tmp_path):
    for seed, (secrecy, energy) in enumerate([(10.0, 1000.0), (20.0, 2000.0), (30.0, 3000.0)]):
        _write_run(tmp_path, Run("approach", "sac-cvae", True, None, 100, seed),
                   {"total_secrecy_rate": secrecy, "total_energy_j": energy, "total_reward": -secrecy},
                   train_s=60.0 * (seed + 1))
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
    rows = {line.split(" | ")[1]: line.rstrip(" |").split(" | ")[-1] for line in markdown.splitlines()
            if line.startswith("| approach")}
    assert rows["SAC-CVAE"] == "2.0" and rows["Greedy"] == "not trained"  # training minutes, mean per run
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
    _write_run(tmp_path, Run("approach", "sac", True, (0.8, 0.2), 1000, 0),  # a longer run of one weighting:
               {"total_secrecy_rate": 90.0, "total_energy_j": 50.0})           # not joined to the others' front
    (row,) = pareto_rows(load_results(tmp_path))
    assert row["method"] == "SAC" and row["steps"] == 100 and row["reference_energy_j"] == pytest.approx(220.0)
    assert row["hypervolume"] == pytest.approx(10 * 120 + 20 * 20 - 10 * 20)
    assert [p["w_secrecy"] for p in row["front"]] == [0.4, 0.8]


def test_the_report_command_refuses_a_folder_without_runs(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no finished runs" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_the_papers_claims_are_checked_by_the_spec_rule(tmp_path):
    from marjam.analysis.claims import check_claims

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
    from marjam.analysis.results import default_point, method_label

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


def _paper_grid(root, seeds=3, steps=10_000, scenario="approach"):
    """SAC-CVAE, SAC, DDPG, TD3, PPO and the floors hover and random at a scenario's default point
    with `seeds` seeds of `steps` env steps, and SAC-CVAE without jamming: values with known
    answers (SAC-CVAE's secrecy clipped to 0 on two seeds of three, so its t interval reaches
    below 0; energies 31.6-34 kJ)."""
    values = {"sac-cvae": (100.0, 31_600.0, 50.0), "sac": (50.0, 32_000.0, 10.0), "ddpg": (60.0, 33_000.0, 5.0),
              "td3": (40.0, 33_500.0, 0.0), "ppo": (20.0, 34_000.0, -20.0), "hover": (5.0, 32_500.0, -100.0),
              "random": (0.0, 33_800.0, -150.0)}
    for seed in range(seeds):
        for algo, (secrecy, energy, reward) in values.items():
            trained = algo not in ("hover", "random")
            if algo == "sac-cvae":
                secrecy = [0.0, 0.0, 3 * secrecy][seed % 3]
            _write_run(root, Run(scenario, algo, True, None, steps if trained else 0, seed),
                       {"total_secrecy_rate": secrecy, "total_energy_j": energy + 10.0 * seed,
                        "total_reward": reward + seed, "rate_violations": [0.0, 0.0, 9.0][seed % 3]},
                       curve=[reward - 100.0, reward + seed] if trained else ())
        _write_run(root, Run(scenario, "sac-cvae", False, None, steps, seed),
                   {"total_secrecy_rate_unclipped": -50.0 - seed, "total_energy_j": 15_000.0})


@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures the report draws, kept as they are saved: {file name: figure}."""
    from marjam.analysis import figures as report_figures

    figures = {}
    save = report_figures._save

    def keep(fig, path, layout=True):
        figures[path.name] = fig
        return save(fig, path, layout)

    monkeypatch.setattr(report_figures, "_save", keep)
    return figures


def test_a_clipped_quantitys_plotted_interval_stops_at_zero():
    from marjam.analysis.figures import NON_NEGATIVE, plotted_interval

    values = [0.0, 0.0, 69.3]  # clipped per slot: never below 0, yet its t interval reaches -76
    mean, half = mean_ci95(values)
    assert mean - half < -70  # the plain t interval is below what the quantity can be
    for metric in ("total_secrecy_rate", "min_total_secrecy_rate", "total_energy_j", "rate_violations",
                   "interference_violations"):
        assert metric in NON_NEGATIVE
        m, low, high = plotted_interval(values, metric)
        assert (m, low) == (pytest.approx(23.1), 0.0) and high == pytest.approx(mean + half)
    # an unclipped secrecy can be negative: its interval is the t interval itself
    assert plotted_interval(values, "total_secrecy_rate_unclipped")[1] == pytest.approx(mean - half)
    assert plotted_interval(values, "total_reward")[1] == pytest.approx(mean - half)
    assert plotted_interval([5.0], "total_secrecy_rate") == (5.0, 5.0, 5.0)  # one seed: no interval


def test_an_energy_axis_zooms_on_the_data_and_says_where_it_starts():
    from marjam.analysis.figures import zoomed_limits

    bottom, top = zoomed_limits(31_600 * 1e-3, 34_000 * 1e-3)
    assert 29.0 <= bottom < 31.6 and 34.0 < top <= 36.0  # not from 0: the differences show
    assert bottom == round(bottom)  # a round number to name in the label
    assert zoomed_limits(0.5, 30.0)[0] == 0.0  # never below the quantity's bound
    assert zoomed_limits(-40.0, -10.0, lower_bound=None)[0] < -40.0


def test_the_objectives_figure_clips_whiskers_zooms_energy_and_explains_missing_bars(tmp_path, drawn):
    from marjam.analysis.figures import objectives

    _paper_grid(tmp_path)
    _write_run(tmp_path, Run("approach", "greedy", True, None, 0, 0),
               {"total_secrecy_rate": 30.0, "total_energy_j": 33_000.0})  # one seed: no whisker
    [(path, notes)] = objectives(load_results(tmp_path), tmp_path)
    secrecy, energy = drawn[path.name].axes
    whiskers = [seg for c in secrecy.containers if hasattr(c, "lines") and c.lines[2]
                for seg in c.lines[2][0].get_segments()]
    assert whiskers and min(float(np.min(seg[:, 1])) for seg in whiskers) >= 0.0
    assert any(float(np.min(seg[:, 1])) == 0.0 for seg in whiskers)  # SAC-CVAE's, cut at 0
    bottom = energy.get_ylim()[0]
    assert 29.0 <= bottom < 31.6 and f"axis starts at {bottom:g} kJ" in energy.get_ylabel()
    text = " ".join(notes)
    assert "Heuristic: not in this experiment" in text  # the missing bar, said
    assert "SAC-CVAE (to -" in text and "cut at 0" in text
    assert "Greedy (1)" in text and "one seed has no whisker" in text


def test_convergence_puts_a_few_methods_per_panel_planners_as_lines_and_the_legend_outside(tmp_path, drawn):
    from marjam.analysis.figures import THOUSANDS, convergence

    assert [THOUSANDS(s, 0) for s in (0, 500, 20_000, 120_000, 1_250_000)] == ["0", "500", "20k", "120k", "1250k"]
    _paper_grid(tmp_path)
    [(path, notes)] = convergence(load_results(tmp_path), tmp_path)
    fig = drawn[path.name]
    fig.canvas.draw()
    assert [ax.get_title() for ax in fig.axes] == ["SAC-CVAE against SAC", "SAC-CVAE against DDPG and TD3",
                                                   "SAC-CVAE against PPO"]
    for ax in fig.axes:
        curves = [line for line in ax.get_lines() if len(set(line.get_xdata())) > 1 and "planner" not in line.get_label()]
        assert curves[0].get_label().startswith("SAC-CVAE") and len(curves) <= 3
        planners = {line.get_label(): sorted(set(line.get_ydata())) for line in ax.get_lines()
                    if "planner" in line.get_label()}
        assert planners == {"Hover (planner, test seeds)": [pytest.approx(-99.0)],
                            "Random (planner, test seeds)": [pytest.approx(-149.0)]}  # flat lines, no band
        legend, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
        assert legend.y1 <= box.y0  # below the plot area, not over the curves
        assert ax.get_xscale() == "linear"  # one budget
        assert ax.xaxis.get_major_formatter() is THOUSANDS
    assert any("No line for Greedy, Heuristic: not in this experiment" in n for n in notes)


def test_figures_read_each_learner_at_its_largest_budget_and_the_claims_at_one_budget(tmp_path, drawn):
    """A longer run of one baseline (PPO, whose on-policy curve flattens late) replaces its own
    shorter runs at the default point, and leaves every other method at its budget; a claim reads
    the learners it compares at one budget, and a pair that shares none is not compared."""
    from marjam.analysis.claims import check_claims, claims_markdown
    from marjam.analysis.figures import convergence, objectives
    from marjam.analysis.results import default_point

    _paper_grid(tmp_path)
    for seed in range(3):
        _write_run(tmp_path, Run("approach", "ppo", True, None, 60_000, seed),
                   {"total_secrecy_rate": 400.0 + seed, "total_reward": 90.0}, curve=[80.0, 90.0 + seed])
    results = load_results(tmp_path)
    budgets = {(r.method, r.run.steps) for r in default_point(results, "approach") if r.run.trained}
    assert budgets == {("SAC-CVAE", 10_000), ("SAC", 10_000), ("DDPG", 10_000), ("TD3", 10_000), ("PPO", 60_000)}
    assert {r.run.steps for r in default_point(results, "approach", steps=10_000) if r.run.trained} == {10_000}
    claims = {c["claim"]: c for c in check_claims(results)}
    against_ppo = claims["SAC-CVAE above PPO in total secrecy"]
    # 100 against PPO's 20 at SAC-CVAE's 10,000, not the longer run's 401; SAC-CVAE's seeds spread 0-300
    assert against_ppo["evidence"] == "100.0 vs 20.0 bit/s/Hz (at 10,000 env steps)"
    assert not against_ppo["holds"] and against_ppo["reason"] == "within two standard errors (gap 80.0, 2 SE 200.0)"
    assert "**no** (within two standard errors (gap 80.0, 2 SE 200.0))" in claims_markdown([against_ppo])
    only_long = tmp_path / "only-long"  # PPO only at 60,000: no budget the two share
    for seed in range(3):
        for algo, steps in (("sac-cvae", 10_000), ("ppo", 60_000)):
            _write_run(only_long, Run("approach", algo, True, None, steps, seed),
                       {"total_secrecy_rate": 100.0 + seed, "total_energy_j": 1000.0}, curve=[1.0, 2.0 + seed])
    unread = {c["claim"]: c for c in check_claims(load_results(only_long))}["SAC-CVAE above PPO in total secrecy"]
    assert unread["holds"] is None and not unread["decided"]
    assert unread["not_decided_because"] == "no training budget both were run at (SAC-CVAE: 10,000; PPO: 60,000 env steps)"
    assert claims_markdown([unread]).count("| not decided (no training budget both were run at (") == 1
    [(_, notes)] = objectives(results, tmp_path)
    assert "Each learner at its own largest budget: PPO at 60,000 env steps; the others at 10,000." in notes
    [(path, _)] = convergence(results, tmp_path)
    assert {ax.get_xscale() for ax in drawn[path.name].axes} == {"log"}  # 6x apart: the short curves not squeezed


def test_a_claim_reads_the_budget_where_its_learners_have_the_seeds_to_decide(tmp_path):
    """A longer budget where one learner has only 2 seeds so far (its other runs still training)
    does not pull the claim there and leave it undecided: it stays at the budget where both have
    MIN_SEEDS seeds, and moves to the longer one once both do."""
    from marjam.analysis.claims import check_claims

    _paper_grid(tmp_path)

    def against_sac():
        return {c["claim"]: c for c in check_claims(load_results(tmp_path))}["SAC-CVAE above SAC in total secrecy"]

    for seed in range(3):
        _write_run(tmp_path, Run("approach", "sac-cvae", True, None, 60_000, seed),
                   {"total_secrecy_rate": 500.0 + seed}, curve=[1.0, 2.0])
    for seed in range(2):
        _write_run(tmp_path, Run("approach", "sac", True, None, 60_000, seed),
                   {"total_secrecy_rate": 900.0 + seed}, curve=[1.0, 2.0])
    row = against_sac()
    assert row["decided"] and row["evidence"] == "100.0 vs 50.0 bit/s/Hz (at 10,000 env steps)"
    _write_run(tmp_path, Run("approach", "sac", True, None, 60_000, 2), {"total_secrecy_rate": 902.0}, curve=[1.0, 2.0])
    row = against_sac()
    assert row["decided"] and not row["holds"] and row["evidence"] == "501.0 vs 901.0 bit/s/Hz (at 60,000 env steps)"


@pytest.mark.parametrize("seeds, steps, why", [(2, 10_000, "2 seeds, needs 3"),
                                               (3, 256, "256 env steps of training, needs 5,000"),
                                               (3, 10_000, "")])
def test_claims_the_seeds_or_the_budget_cannot_decide_are_not_decided(tmp_path, seeds, steps, why):
    from marjam.analysis.claims import (
        MIN_DECIDING_BUDGET,
        MIN_SEEDS,
        check_claims,
        claims_markdown,
    )

    assert (MIN_SEEDS, MIN_DECIDING_BUDGET) == (3, 5_000)
    _paper_grid(tmp_path, seeds, steps)
    claims = check_claims(load_results(tmp_path))
    assert claims and all(c["decided"] == (not why) and c["not_decided_because"] == why for c in claims)
    table = claims_markdown(claims)
    rows = [line for line in table.splitlines() if line.startswith("| approach")]
    if why:
        assert all(f"| not decided ({why}; measured: " in line for line in rows)
        assert "**no**" not in table and "| yes |" not in table
    else:
        assert "not decided" not in "".join(rows) and all(("| yes |" in r) != ("| **no**" in r) for r in rows)
    holds = {c["claim"]: c["holds"] for c in claims}  # what the runs measure, decided or not
    assert holds["SAC-CVAE's converged reward above PPO's (Figs. 6-7)"]
    assert not holds["non-jamming total secrecy (unclipped) about 0"]


def test_the_page_states_budget_and_seeds_first_and_captions_every_figure(tmp_path):
    _paper_grid(tmp_path, seeds=2, steps=256)
    written, skipped = write_report(tmp_path, progress=False)
    page = written["RESULTS.md"].read_text()
    head = page[:page.index("## Summary")]
    assert "- **Training budget:** 256 env steps per trained run" in head
    assert "- **Seeds:** 0, 1: 2 per group." in head
    assert "0 hold, 0 do not, 12 not decided" in head and "**These runs decide none of the paper's claims**" in head
    with open(written["claims.csv"]) as f:
        table = list(csv.DictReader(f))
    assert list(table[0])[:4] == ["scenario", "claim", "holds", "evidence"]  # unchanged, a column added
    assert {row["decided"] for row in table} == {"False"}
    figures = page[page.index("## Figures"):]
    pngs = [name for name in written if name.endswith(".png")]
    assert pngs
    for name in pngs:  # every figure is followed by its caption
        after = figures[figures.index(f"]({name})"):].split("\n")
        assert after[2].startswith("*") and len(after[2]) > 100, after[:3]
    assert "No bar for Greedy, Heuristic: not in this experiment." in figures
    assert "### Figures not drawn" in figures and f"Fig. 10: weight sensitivity: {skipped['fig10']}" in figures


def test_the_trajectories_caption_explains_its_markers():
    from marjam.analysis.figures import caption

    text = caption("fig08_09_trajectories_approach.png")
    assert "a dot marks where" in text and "a cross where it ends" in text and "the square where the vessel ends" in text


def test_the_report_command_prints_a_short_summary_naming_the_files(tmp_path, capsys):
    _paper_grid(tmp_path)
    assert main(["report", str(tmp_path), "--no-upper-bound"]) == 0
    printed = capsys.readouterr()
    lines = printed.out.splitlines()
    assert 6 <= len(lines) <= 20 and max(map(len, lines)) <= 120, lines
    assert "| scenario |" not in printed.out  # not the summary table
    words = " ".join(printed.out.split())  # a long folder name wraps the first line
    assert words.startswith(f"read 24 finished runs under {tmp_path}: 1 scenario, 10,000 env steps per trained run, "
                            "seeds 0-2")
    # SAC-CVAE's mean total reward (51) is the best; the floors follow
    assert "  approach (w1 0.6 / w2 0.4): SAC-CVAE 51.0 (100.0 bit/s/Hz, 31,610 J, 3 seeds); floors Hover -99.0, " \
           "Random -149.0" in lines
    assert any(line.startswith("the paper's claims: ") and "not decided" in line for line in lines)
    report = tmp_path / "report"
    assert f"  the results page: {report / 'RESULTS.md'}" in lines
    for name in ("summary.csv", "summary.md", "claims.csv", "claims.md", "fig04_05_objectives_approach.png"):
        assert name in printed.out and (report / name).is_file()
    assert "(no fig10 figure: needs a method run at two or more reward weightings)" in printed.err
    assert "without run.json" not in printed.err


def test_the_report_says_which_run_folders_it_left_out_unfinished(tmp_path, capsys):
    _paper_grid(tmp_path)
    (tmp_path / "approach-sac-n20000-seed9-0123abcd").mkdir()
    (tmp_path / "approach-sac-n20000-seed9-0123abcd" / "metrics.jsonl").write_text("")  # killed, or running
    assert main(["report", str(tmp_path), "--no-upper-bound"]) == 0
    assert ("(1 run folder(s) without run.json, killed or still running, not reported: "
            "approach-sac-n20000-seed9-0123abcd)") in capsys.readouterr().err


def test_several_results_folders_read_as_one_count_a_planner_run_once(tmp_path):
    # a planner's evaluation depends on its grid point only: two experiments' copies are one run
    for folder in ("claims", "results"):
        _write_run(tmp_path / folder, Run("approach", "hover", True, None, 0, 0), {"total_reward": 38.0})
    _write_run(tmp_path / "claims", Run("approach", "sac", True, None, 40_000, 0), {"total_reward": 220.0})
    _write_run(tmp_path / "results", Run("approach", "sac", True, None, 10_000, 0), {"total_reward": 200.0})
    copies = {}
    results = load_results([tmp_path / "claims", tmp_path / "results"], copies)
    assert sorted((r.run.algo, r.run.steps) for r in results) == [("hover", 0), ("sac", 10_000), ("sac", 40_000)]
    assert list(copies.values()) == [tmp_path / "claims" / "approach-hover-seed0"]
    rows = {(row["method"], row["steps"]): row["seeds"] for row in summary_rows(results)}
    assert rows == {("SAC", 10_000): 1, ("SAC", 40_000): 1, ("Hover", 0): 1}
    written, _ = write_report([tmp_path / "claims", tmp_path / "results"], upper_bounds=False, progress=False)
    assert written["RESULTS.md"] == tmp_path / "claims" / "report" / "RESULTS.md"


def test_the_ablation_compares_its_variants_at_one_budget_never_across_budgets(tmp_path, drawn):
    from marjam.analysis.figures import ablation

    # SAC and SAC-CVAE at 40,000 env steps; all four variants at 10,000: the figure takes 10,000
    for seed in range(2):
        for algo, predictor in (("sac", None), ("sac-cvae", None)):
            _write_run(tmp_path, Run("approach", algo, True, None, 40_000, seed, predictor=predictor), {})
        for algo, predictor in (("sac", None), ("sac", True), ("sac-cvae", None), ("sac-cvae", False)):
            _write_run(tmp_path, Run("approach", algo, True, None, 10_000, seed, predictor=predictor), {})
    ablation(load_results(tmp_path), tmp_path)
    axes = drawn["ablation.png"].axes[0]
    assert axes.get_title() == "approach, 10,000 env steps: ablation"
    assert [t.get_text() for t in axes.get_xticklabels()] == ["SAC", "SAC + LSTM", "SAC-CVAE (no LSTM)", "SAC-CVAE"]


def test_runs_at_one_grid_point_with_other_settings_are_another_method_never_pooled(tmp_path):
    """A tuned config's runs beside the defaults' (same scenario, algorithm, budget, seeds): two
    rows, the tuned one named by what it changed; evaluation-only fields change nothing."""
    from marjam.analysis.results import changed_settings
    from marjam.learning.algorithms import algo_config_for

    defaults = dataclasses.asdict(algo_config_for("sac"))
    for seed in range(2):
        run = Run("approach", "sac", True, None, 100, seed)
        _write_run(tmp_path, run, {"total_reward": 10.0}, train={"eval_episodes": 10}, algo_config=defaults)
        _write_run(tmp_path, run, {"total_reward": 30.0}, folder_name=f"tuned-{seed}",
                   train={"envs": 32, "updates_per_step": 0.25, "eval_episodes": 10},
                   algo_config={**defaults, "lr": 0.001})
    rows = {row["method"]: row for row in summary_rows(load_results(tmp_path))}
    assert rows["SAC"]["total_reward_mean"] == 10.0 and rows["SAC"]["seeds"] == 2
    tuned = rows["SAC (updates_per_step 0.25, lr 0.001)"]
    assert tuned["total_reward_mean"] == 30.0 and tuned["seeds"] == 2
    # envs 32, stated, is approach's default: not a change (where the budget binds, 8 is the default)
    approach, budget = load_scenario("approach"), load_scenario("budget")
    assert changed_settings(run, {"train": {"envs": 32}}, budget) == {"envs": 32}
    assert changed_settings(Run("approach", "sac", True, None, 100, 0, gamma=0.97),
                            {"algo_config": {**defaults, "gamma": 0.97}}, approach) == {}  # a grid's discount is its own axis
    # where the budget binds SAC-CVAE's default discount is 0.97: a run at it changed nothing, one at
    # the paper's 0.9 changed it, and the paper preset's runs there are named by the preset alone
    from marjam.runs.settings import PRESETS

    on_budget = Run("budget", "sac-cvae", True, None, 100, 0)
    own = dataclasses.asdict(algo_config_for("sac-cvae", scenario=budget))
    assert changed_settings(on_budget, {"algo_config": own}, budget) == {}
    assert changed_settings(on_budget, {"algo_config": {**own, "gamma": 0.9}}, budget) == {"gamma": 0.9}
    paper = PRESETS["paper"]
    assert changed_settings(on_budget, {"train": paper.train, "algo_config": dataclasses.asdict(
        algo_config_for("sac-cvae", paper.algorithm["sac-cvae"], scenario=budget))}, budget) == {"preset": "paper"}


def test_sac_cvae_runs_from_before_its_update_changed_are_named_by_it_alone_or_beside_todays(tmp_path):
    """SAC-CVAE's defaults moved on from the update of 27b71ef: a run.json saved before its config
    gained the update's fields (without them, or with them all at their legacy values, q_scale at
    its old 2.5) is "SAC-CVAE (update of 27b71ef)", even with no run at today's defaults beside it:
    its rows are not today's method's, and a run at today's defaults is "SAC-CVAE"."""
    from marjam.analysis.results import changed_settings
    from marjam.learning.sac import SACCVAEConfig, SACConfig
    from marjam.validation import legacy_values

    old = {**dataclasses.asdict(SACConfig()), "use_cvae": True}  # the dict every SAC-CVAE run saved then
    legacy = legacy_values(SACCVAEConfig)
    approach = load_scenario("approach")
    run = Run("approach", "sac-cvae", True, None, 100, 0)
    assert changed_settings(run, {"algo_config": old}, approach) == {"update": "of 27b71ef"}
    assert changed_settings(run, {"algo_config": {**old, **legacy, "lr": 0.001}}, approach) == \
        {"update": "of 27b71ef", "lr": 0.001}
    today = dataclasses.asdict(SACCVAEConfig())
    moved = {k: v for k, v in legacy.items() if v != today[k]}  # the update's fields that moved
    assert set(moved) == {"alpha_lr", "alpha_min", "regulariser", "lambda_without_bonus", "q_normalised",
                          "zeta_value", "residual", "residual_space"}
    # the update of 27b71ef ran q_scale 2.5: a run of it at another is named by both, even at today's 1
    assert changed_settings(run, {"algo_config": {**old, "q_scale": 1.0}}, approach) == \
        {"update": "of 27b71ef", "q_scale": 1.0}
    assert changed_settings(run, {"algo_config": {**old, "q_scale": 2.0}}, approach) == \
        {"update": "of 27b71ef", "q_scale": 2.0}
    assert changed_settings(run, {"algo_config": today}, approach) == {}
    assert changed_settings(run, {"algo_config": {**today, "regulariser": "sum"}}, approach) == {"regulariser": "sum"}
    # the defaults of eeaa927, before the residual: today's without it, named by that update alone
    before_residual = {**today, "residual": 0.0, "residual_space": "action"}
    assert changed_settings(run, {"algo_config": before_residual}, approach) == {"update": "of eeaa927"}
    assert changed_settings(run, {"algo_config": {**before_residual, "lr": 0.001}}, approach) == \
        {"update": "of eeaa927", "lr": 0.001}
    assert changed_settings(run, {"algo_config": {**today, "residual": 0.0}}, approach) == {"residual": 0.0}
    _write_run(tmp_path / "eeaa927", run, {"total_reward": 10.0}, train={"eval_episodes": 10},
               algo_config=before_residual)
    assert [row["method"] for row in summary_rows(load_results(tmp_path / "eeaa927"))] == ["SAC-CVAE (update of eeaa927)"]
    for seed in range(2):
        _write_run(tmp_path, Run("approach", "sac-cvae", True, None, 100, seed), {"total_reward": 10.0},
                   train={"eval_episodes": 10}, algo_config=old)
    rows = {row["method"]: row for row in summary_rows(load_results(tmp_path))}
    assert set(rows) == {"SAC-CVAE (update of 27b71ef)"} and rows["SAC-CVAE (update of 27b71ef)"]["seeds"] == 2
    _write_run(tmp_path, Run("approach", "sac-cvae", True, None, 100, 5), {"total_reward": 10.0},
               train={"eval_episodes": 10}, algo_config=today)
    assert {row["method"] for row in summary_rows(load_results(tmp_path))} == {"SAC-CVAE (update of 27b71ef)", "SAC-CVAE"}


def test_jamming_is_paired_with_non_jamming_method_by_method_at_the_non_jamming_budget(tmp_path, drawn):
    """Figs. 3 and 11 pair each non-jamming method with its own settings' jamming runs (today's
    defaults with today's, the update of 27b71ef with its own), read at the non-jamming runs'
    budget even where the jamming method ran longer: never one bar pooling both updates."""
    from marjam.analysis.figures import jamming_pairs, jamming_vs_nonjamming
    from marjam.learning.sac import SACCVAEConfig, SACConfig

    old = {**dataclasses.asdict(SACConfig()), "use_cvae": True}
    today = dataclasses.asdict(SACCVAEConfig())
    for seed in range(3):
        for config, secrecy in ((today, 300.0), (old, 200.0)):
            for jamming, steps in ((True, 100), (False, 100), (True, 400)):
                run = Run("approach", "sac-cvae", jamming, None, steps, seed)
                _write_run(tmp_path, run, {"total_secrecy_rate": secrecy + steps + seed,
                                           "total_secrecy_rate_unclipped": -secrecy},
                           folder_name=f"{run.name}-{secrecy:g}", train={"eval_episodes": 10}, algo_config=config)
    results = load_results(tmp_path)
    pairs = {twin: (on, off) for twin, on, off in jamming_pairs(results, "approach")}
    assert set(pairs) == {"SAC-CVAE", "SAC-CVAE (update of 27b71ef)"}
    for twin, secrecy in (("SAC-CVAE", 300.0), ("SAC-CVAE (update of 27b71ef)", 200.0)):
        on, off = pairs[twin]
        assert sorted(r.value("total_secrecy_rate") for r in on) == [secrecy + 100 + s for s in range(3)]
        assert {r.run.steps for r in on + off} == {100} and {r.value("total_secrecy_rate_unclipped") for r in off} == {-secrecy}
    [(path, notes)] = jamming_vs_nonjamming(results, tmp_path)
    assert "approach: each method with jamming on and off at one budget, its non-jamming runs' (100 env steps)." in notes
    labels = [t.get_text() for t in drawn[path.name].axes[0].get_xticklabels()]
    assert sorted(label.replace("\n", " ") for label in labels) == ["SAC-CVAE", "SAC-CVAE (update of 27b71ef)"]


def test_paper_preset_runs_are_named_so_alone_and_left_out_of_the_claims(tmp_path):
    """Runs at the paper preset's settings are "SAC (paper preset)" even with no default run beside
    them (a budget of their own), so no row pools them with the defaults' and the claims, which are
    about the defaults, read none of them."""
    from marjam.analysis.claims import check_claims
    from marjam.learning.algorithms import algo_config_for
    from marjam.runs.settings import PRESETS

    paper = {"envs": 8, "updates_per_step": 1.0, "final_policy": "last", "eval_episodes": 10}
    for seed in range(3):
        for algo, secrecy in (("sac-cvae", 300.0), ("sac", 100.0)):
            config = dataclasses.asdict(algo_config_for(algo, PRESETS["paper"].algorithm[algo]))
            _write_run(tmp_path, Run("approach", algo, True, None, 10_000, seed), {"total_secrecy_rate": secrecy},
                       folder_name=f"paper-{algo}-{seed}", train=paper, algo_config=config)
            _write_run(tmp_path, Run("approach", algo, True, None, 40_000, seed), {"total_secrecy_rate": 50.0},
                       train={"eval_episodes": 10}, algo_config=dataclasses.asdict(algo_config_for(algo)))
    methods = {(row["method"], row["steps"]) for row in summary_rows(load_results(tmp_path))}
    assert methods == {("SAC-CVAE (paper preset)", 10_000), ("SAC (paper preset)", 10_000),
                       ("SAC-CVAE", 40_000), ("SAC", 40_000)}
    (row,) = [c for c in check_claims(load_results(tmp_path)) if c["claim"] == "SAC-CVAE above SAC in total secrecy"]
    assert row["evidence"] == "50.0 vs 50.0 bit/s/Hz (at 40,000 env steps)" and row["reason"] == "below"


def test_a_planner_whose_runs_are_alike_is_one_run_spread_over_its_episodes(tmp_path):
    from marjam.analysis.report import summary_markdown

    for seed in range(3):
        _write_run(tmp_path, Run("approach", "hover", True, None, 0, seed), {"total_reward": 38.0})
        _write_run(tmp_path, Run("approach", "random", True, None, 0, seed), {"total_reward": 40.0 + seed})
    rows = {row["method"]: row for row in summary_rows(load_results(tmp_path))}
    assert rows["Hover"]["alike"] and not rows["Random"]["alike"]
    assert rows["Hover"]["total_reward_ci95"] == 0.0  # over its 2 episodes (std 0), not NaN over 3 equal seeds
    table = summary_markdown(list(rows.values()))
    assert "| approach | Hover | 0.6 / 0.4 | not trained | 1 run (3 alike) |" in table
    assert "| approach | Random | 0.6 / 0.4 | not trained | 3 |" in table


def test_a_per_scenario_figures_heading_names_a_scenario_with_underscores_whole(tmp_path):
    from marjam.analysis.report import results_page

    _paper_grid(tmp_path)
    page = results_page(load_results(tmp_path), {}, ["fig04_05_objectives_random_walk.png",
                                                     "fig06_07_convergence_approach.png"], "f/")
    assert "### Figs. 4-5: objectives by method, random_walk\n" in page
    assert "### Figs. 6-7: convergence, approach\n" in page


def test_the_gap_table_shows_best_over_warm_starts_bounds_with_a_percentage_and_leaves_older_ones_out(tmp_path):
    from marjam.analysis.report import upper_bound_rows

    results = tmp_path / "results"
    for seed, (own, bound) in enumerate(((100.0, 250.0), (150.0, 250.0))):
        folder = _write_run(results, Run("approach", "heuristic", True, None, 0, seed), {"total_reward": own})
        write_json(folder / "upper_bound.json", {"total_reward": bound, "gap": bound - own,
                                                 "start": {"total_reward": own}, "warm_starts": {"heuristic": bound},
                                                 "solver_version": BOUND_SOLVER_VERSION})
    old = _write_run(results, Run("approach", "hover", True, None, 0, 0), {"total_reward": 36.0})
    write_json(old / "upper_bound.json", {"total_reward": 60.0, "gap": 24.0, "start": {"total_reward": 36.0}})
    (row,) = upper_bound_rows(load_results(results))  # hover's bound is the old solver's: no row
    assert (row["method"], row["seeds"], row["bound_reward_mean"]) == ("Heuristic", 2, 250.0)
    assert row["percent_of_bound_mean"] == pytest.approx(50.0)  # (40% + 60%) / 2


def test_runs_of_one_episode_share_its_best_bound_even_under_an_older_form_of_its_key(tmp_path):
    from conftest import recorded_episode

    from marjam.analysis.report import compute_upper_bounds
    from marjam.analysis.upper_bound import episode_key
    from marjam.episodes import save_episode
    from marjam.policies import HoverPolicy

    results, scenario = tmp_path / "results", load_scenario("approach")
    episode = recorded_episode(scenario, HoverPolicy(scenario), 1000)
    key = episode_key(scenario, episode)
    for name, bound, stored_key in (("heuristic", 239.4, "an older form of the key"), ("greedy", 240.1, key)):
        folder = _write_run(results, Run("approach", name, True, None, 0, 0), {"total_reward": 100.0})
        save_episode(episode, folder / "episodes")
        write_json(folder / "upper_bound.json", {"total_reward": bound, "gap": bound - 100.0, "key": stored_key,
                                                 "start": {"total_reward": 100.0}, "iterations": 0,
                                                 "solver_version": BOUND_SOLVER_VERSION})
    runs = load_results(results)
    compute_upper_bounds(runs, progress=False)
    assert [(r.upper_bound["key"], r.upper_bound["total_reward"]) for r in runs] == [(key, 240.1)] * 2
    again = {r.folder.name.split("-")[1]: r.upper_bound for r in load_results(results)}  # rewritten on disk
    assert again["heuristic"]["key"] == key and again["heuristic"]["total_reward"] == 240.1


def test_the_report_bounds_the_predictors_ablations_and_variants_beside_the_default_point_and_nothing_else(tmp_path):
    from marjam.analysis.report import runs_to_bound

    results = tmp_path / "results"
    sac, lstm = Run("extended", "sac", True, None, 1000, 0), Run("extended", "sac", True, None, 1000, 0, predictor=True)
    _write_run(results, sac, {"total_reward": 1.0}, folder_name="sac")
    _write_run(results, lstm, {"total_reward": 1.0}, folder_name="sac + lstm")
    _write_run(results, lstm, {"total_reward": 2.0}, folder_name="sac + lstm, normalised critics",
               algo_config={"critic_layer_norm": True})
    _write_run(results, Run("extended", "sac", True, None, 1000, 0, actor="joint"), {"total_reward": 1.0},
               folder_name="joint")
    _write_run(results, Run("extended", "sac", True, None, 500, 0), {"total_reward": 1.0}, folder_name="smaller budget")
    _write_run(results, Run("extended", "heuristic", True, None, 0, 0), {"total_reward": 1.0}, folder_name="heuristic")
    for folder in results.iterdir():
        (folder / "episodes").mkdir()
    bounded = sorted(r.folder.name for r in runs_to_bound(load_results(results)))
    assert bounded == ["heuristic", "sac", "sac + lstm", "sac + lstm, normalised critics"]


def test_the_gap_figure_draws_each_methods_share_of_the_bound_and_names_the_methods_without_one(tmp_path):
    from marjam.analysis.figures import upper_bound_gap

    results = tmp_path / "results"
    for seed in (0, 1):
        folder = _write_run(results, Run("approach", "heuristic", True, None, 0, seed), {"total_reward": 100.0})
        write_json(folder / "upper_bound.json", {"total_reward": 250.0, "gap": 150.0, "start": {"total_reward": 100.0},
                                                 "warm_starts": {"heuristic": 250.0},
                                                 "solver_version": BOUND_SOLVER_VERSION})
    _write_run(results, Run("approach", "hover", True, None, 0, 0), {"total_reward": 36.0})
    ((path, notes),) = upper_bound_gap(load_results(results), tmp_path / "figures")
    assert path.is_file() and path.stat().st_size > 0
    assert any("no bar for Hover" in n for n in notes)
