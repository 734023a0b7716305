"""`marjam tune`: an Optuna study in SQLite that prunes on validation evaluations, resumes after a
kill, never evaluates the test seeds, and ends with a config file `train` and experiment files take."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

optuna = pytest.importorskip("optuna")

from marjam.cli import main  # noqa: E402
from marjam.experiments import experiment_from_dict, load_training_config  # noqa: E402
from marjam.scenario import load_scenario  # noqa: E402
from marjam.tuning import SEARCH_SPACES, Tuning  # noqa: E402

# SAC is the quickest learner to tune; the budgets here are seconds
TINY = ["approach", "--algo", "sac", "--budget", "600", "--eval-every", "200"]


def _study(out, name="approach-sac"):
    return optuna.load_study(study_name=name, storage=f"sqlite:///{out / 'study.db'}")


def _trial_eval_seeds(out):
    return {json.loads((folder / "eval.json").read_text())["seed"] for folder in out.glob("trial-*")}


def test_tune_writes_the_best_trial_as_a_config_that_train_and_experiments_take(tmp_path, capsys):
    out = tmp_path / "tune"
    assert main(["tune", *TINY, "--trials", "3", "--out", str(out)]) == 0
    study = _study(out)
    finished = [t for t in study.trials if t.state.is_finished()]
    assert len(finished) == 3
    best = study.best_trial
    train, algo_config = load_training_config(out / "best.yaml")
    space = SEARCH_SPACES["sac"]
    assert train == {k: v for k, v in best.params.items() if space[k].train}
    assert algo_config == {"sac": {k: v for k, v in best.params.items() if not space[k].train}}
    assert f"{best.value:.2f}" in capsys.readouterr().out
    # the trials' closing evaluations, like their periodic ones, are on validation seeds
    assert _trial_eval_seeds(out) == {2000}

    run = tmp_path / "run"
    assert main(["train", "approach", "--config", str(out / "best.yaml"), "--steps", "64", "--eval-every", "64",
                 "--no-compare", "--out", str(run)]) == 0
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["algo"] == "sac"  # the config file's one algorithm
    assert config["train"]["envs"] == train["envs"]
    assert config["train"]["updates_per_step"] == pytest.approx(train["updates_per_step"])
    for key, value in algo_config["sac"].items():
        assert config["algorithm"][key] == pytest.approx(value)

    experiment = experiment_from_dict({"name": "x", "scenarios": ["approach"], "algorithms": ["sac"],
                                       "budgets": [64], "config": str(out / "best.yaml"),
                                       "train": {"envs": 4}}, source="x.yaml")
    assert experiment.train["envs"] == 4  # the experiment file's own value wins
    assert experiment.train["updates_per_step"] == pytest.approx(train["updates_per_step"])
    assert experiment.algo_config["sac"]["lr"] == pytest.approx(algo_config["sac"]["lr"])


def test_a_second_tune_runs_only_the_missing_trials_and_refuses_another_task(tmp_path):
    out = tmp_path / "tune"
    assert main(["tune", *TINY, "--trials", "2", "--out", str(out)]) == 0
    first = [(t.number, t.value, t.params) for t in _study(out).trials]
    assert main(["tune", *TINY, "--trials", "3", "--out", str(out)]) == 0
    trials = _study(out).trials
    assert len(trials) == 3
    assert [(t.number, t.value, t.params) for t in trials[:2]] == first  # loaded, not redone
    assert trials[2].params not in [t.params for t in trials[:2]]  # the second process draws its own points
    assert main(["tune", "approach", "--algo", "sac", "--budget", "800", "--trials", "3", "--out", str(out)]) == 2


class _PruneAll(optuna.pruners.BasePruner):
    def prune(self, study, trial):
        return True


def test_a_pruned_trial_stops_at_its_first_evaluation(tmp_path):
    tuning = Tuning(load_scenario("approach"), "sac", trials=2, budget=2000, out=tmp_path, eval_every=200,
                    progress=False, pruner=_PruneAll())
    with pytest.raises(ValueError, match="no trial completed"):
        tuning.run()
    study = _study(tmp_path)
    assert [t.state.name for t in study.trials] == ["PRUNED", "PRUNED"]
    for trial in study.trials:
        metrics = (tmp_path / trial.user_attrs["folder"] / "metrics.jsonl").read_text().splitlines()
        assert len(metrics) == 1  # stopped at its first evaluation, where it was pruned
        assert json.loads(metrics[0])["env_steps"] == trial.user_attrs["pruned_at"] < 2000


def _running_after_a_complete(db):
    if not db.exists():
        return False
    try:
        with sqlite3.connect(db) as c:
            states = [s for (s,) in c.execute("select state from trials")]
    except sqlite3.OperationalError:  # the tables not made yet
        return False
    return "COMPLETE" in states and "RUNNING" in states


def test_a_killed_tuning_run_resumes_its_study_and_its_killed_trial(tmp_path):
    out = tmp_path / "tune"
    command = [sys.executable, "-c", "from marjam.cli import main; raise SystemExit(main())", "tune", "approach", "--algo", "sac", "--budget", "4000",
               "--eval-every", "500", "--trials", "2", "--out", str(out)]
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             env={**os.environ, "PYTHONHASHSEED": "0"})
    try:
        deadline = time.monotonic() + 300
        while not (_running_after_a_complete(out / "study.db") and (out / "trial-0001-approach-sac" / "checkpoint.pt").exists()):
            assert child.poll() is None, "tune ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.2)
        child.send_signal(signal.SIGKILL)
    finally:
        child.wait()
    killed = _study(out).trials[1]
    assert killed.state.name == "RUNNING"  # what a kill leaves in the database

    assert main(["tune", "approach", "--algo", "sac", "--budget", "4000", "--eval-every", "500", "--trials", "2",
                 "--out", str(out)]) == 0
    trials = _study(out).trials
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL", "COMPLETE"]
    retry = trials[2]
    assert retry.params == killed.params and retry.system_attrs["failed_trial"] == 1
    assert retry.user_attrs["folder"] == "trial-0001-approach-sac"  # continued in the killed trial's folder
    steps = [json.loads(line)["env_steps"] for line in
             (out / "trial-0001-approach-sac" / "metrics.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)) and steps[-1] >= 4000
    assert not (out / "trial-0002-approach-sac").exists()


def test_the_tuning_page_lists_the_search_spaces_as_they_are():
    from pathlib import Path

    from marjam.tuning import search_space_table

    assert search_space_table() in (Path(__file__).parents[2] / "docs" / "tuning.md").read_text()
