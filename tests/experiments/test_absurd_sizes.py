"""Absurd sizes are refused up front (exit 2, a message naming the count), never started, planned for
minutes or crashed on with a MemoryError: episodes, greedy's candidates, the simulator's copies,
budgets, grids, the evaluation's memory, and an estimate over a year of CPU without --yes."""

import time

import pytest
import yaml

from marjam import evaluation
from marjam.cli import main
from marjam.errors import InvalidInput
from marjam.evaluation import evaluate, evaluation_bytes
from marjam.experiments import ExperimentError, experiment_from_dict
from marjam.policies import make_policy
from marjam.sim.simulator import BatchedSimulator


@pytest.mark.parametrize("argv", [
    ["run", "approach", "--policy", "hover", "--episodes", "100000000"],
    ["eval", "--policy", "hover", "--scenario", "approach", "--episodes", "100000000"],
    ["train", "approach", "--steps", "1000000000000000000"],
], ids=["run", "eval", "train"])
def test_a_count_past_its_bound_is_refused_by_the_flag(argv, capsys):
    assert main(argv) == 2
    assert "at most" in capsys.readouterr().err


def test_greedy_candidates_past_the_bound_are_refused_before_evaluating(capsys):
    started = time.perf_counter()
    assert main(["run", "approach", "--policy", "greedy", "--candidates", "100000000", "--episodes", "1"]) == 2
    assert "candidates: 100,000,000" in capsys.readouterr().err
    assert time.perf_counter() - started < 30


def test_the_simulator_refuses_an_absurd_number_of_copies():
    with pytest.raises(InvalidInput, match="num_envs must be at most 1,000,000"):
        BatchedSimulator("approach", num_envs=10 ** 12)


def test_evaluate_refuses_more_episodes_than_its_bound():
    policy, scenario = make_policy("hover", "approach")
    with pytest.raises(InvalidInput, match="at most 100,000 episodes"):
        evaluate(scenario, policy, episodes=10 ** 8, progress=False)


def test_an_evaluation_the_memory_cannot_hold_is_refused_before_it_allocates(monkeypatch):
    """Within the bound (eval_episodes: 100000 is one), but more than the machine holds: refused with
    the estimate, before the copies are allocated, as the replay buffer is (`check_memory`)."""
    import psutil

    needed = evaluation_bytes("approach", 100_000)
    assert 100_000 * 7_000 < needed < 100_000 * 100_000  # bytes per copy: the simulator's arrays, a few times
    small = psutil.virtual_memory()._replace(available=needed // 2)
    monkeypatch.setattr(psutil, "virtual_memory", lambda: small)
    policy, scenario = make_policy("hover", "approach")
    with pytest.raises(InvalidInput, match=r"episodes: 100,000: evaluating them needs about .* GiB"):
        evaluation.check_evaluation_memory(scenario, 100_000)
    made = []
    real = evaluation.BatchedSimulator
    monkeypatch.setattr(evaluation, "BatchedSimulator", lambda *a, **k: made.append(k["num_envs"]) or real(*a, **k))
    with pytest.raises(InvalidInput, match="about .* fit"):
        evaluate(scenario, policy, episodes=100_000, progress=False)
    assert max(made) <= 2  # only the estimate's two small simulators: the 100,000 copies never allocated


def test_greedys_clones_count_in_the_estimate():
    assert evaluation_bytes("approach", 10, scratch_copies=1000) > 50 * evaluation_bytes("approach", 10)


def test_an_absurd_budget_is_refused_by_the_grid():
    with pytest.raises(ExperimentError, match=r"budgets\[0\]: .*at most 1,000,000,000"):
        experiment_from_dict({"name": "x", "algorithms": ["sac"], "budgets": [10 ** 18]})


def test_a_grid_is_counted_before_it_is_planned():
    started = time.perf_counter()
    data = {"name": "x", "algorithms": ["hover"], "seeds": list(range(1000)), "budgets": list(range(1, 1001))}
    with pytest.raises(ExperimentError, match="1,000,000 runs, more than the 10,000"):
        experiment_from_dict(data)
    assert time.perf_counter() - started < 10  # counted, not planned (planning a million runs takes minutes)


def test_an_estimate_over_a_year_of_cpu_needs_yes(tmp_path, capsys, monkeypatch):
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump({"name": "long", "algorithms": ["sac"], "budgets": [900_000_000],
                                    "seeds": list(range(15))}))
    assert main(["experiment", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "estimate: about" in err and "CPU-hours" in err and "--yes" in err
    assert not any((tmp_path / "out").glob("*/run.json"))
    from marjam import experiments

    def started(*args, **kwargs):
        raise SystemExit(7)  # with --yes it starts: stubbed here, its own exit status

    monkeypatch.setattr(experiments, "run_experiment", started)
    with pytest.raises(SystemExit, match="7"):
        main(["experiment", str(path), "--out", str(tmp_path / "out"), "--yes"])
