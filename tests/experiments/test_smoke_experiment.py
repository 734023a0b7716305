"""The shipped smoke experiment end to end, as docs/experiments.md runs it: every run of
experiments/smoke.yaml trained and evaluated, then the report with every table and figure."""

import json
from pathlib import Path

import pytest

from marjam.cli import main
from marjam.experiments import load_experiment

pytestmark = pytest.mark.slow
SMOKE = Path(__file__).resolve().parents[2] / "experiments" / "smoke.yaml"


def test_the_smoke_experiment_runs_and_its_report_draws_every_figure(tmp_path, capsys):
    out = tmp_path / "smoke"
    assert main(["experiment", str(SMOKE), "--out", str(out), "--workers", "2"]) == 0
    folders = load_experiment(SMOKE).folders
    assert len(folders) == 58 and all((out / folder / "run.json").is_file() for folder in folders)
    capsys.readouterr()
    assert main(["report", str(out), "--upper-bound-iterations", "300"]) == 0  # a CI-sized bound
    printed = capsys.readouterr()
    assert "(no " not in printed.err, printed.err  # no figure left out
    report = out / "report"
    expected = {"summary.csv", "summary.md", "pareto.csv", "pareto.md", "upper_bound.csv", "upper_bound.md",
                "fig03_jamming_vs_nonjamming.png", "fig10_weights.png", "fig11_min_secrecy_multi_eve.png",
                "ablation.png", "predictor_error.png", "pareto.png", "upper_bound.png", "layouts.png"}
    for scenario in ("approach", "retreat", "extended"):
        expected |= {f"fig04_05_objectives_{scenario}.png", f"fig06_07_convergence_{scenario}.png",
                     f"fig08_09_trajectories_{scenario}.png"}
    assert expected <= {p.name for p in report.iterdir()}
    for png in report.glob("*.png"):
        assert png.stat().st_size > 10_000, png  # a drawn figure, not an empty canvas
    summary = (report / "summary.md").read_text()
    for method in ("SAC-CVAE", "SAC", "DDPG", "TD3", "PPO", "Greedy", "Heuristic", "Hover", "Random",
                   "SAC-CVAE, non-jamming", "SAC-CVAE (no LSTM)", "SAC + LSTM", "SAC-CVAE (joint actor)"):
        assert f"| {method} |" in summary
    bound = json.loads(next(out.glob("approach-sac-cvae-n256-seed0-*")).joinpath("upper_bound.json").read_text())
    assert bound["total_reward"] >= bound["start"]["total_reward"]
    # every method of a scenario is measured against one bound, kept in the report's cache
    for scenario in ("approach", "retreat", "extended"):
        bounds = [json.loads(f.read_text()) for f in out.glob(f"{scenario}-*/upper_bound.json")]
        assert len(bounds) >= 2 and len({b["total_reward"] for b in bounds}) == 1, scenario
        assert all(b["total_reward"] >= b["start"]["total_reward"] for b in bounds)
    assert len(list((report / "upper_bounds").glob("*.json"))) == 3
    assert "% of bound" in (report / "upper_bound.md").read_text()
