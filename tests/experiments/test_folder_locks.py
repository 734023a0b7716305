"""One writer per folder (`marjam.runs.lock`): a second `marjam experiment`, `train`, `tune` or
`report` on a folder another process is writing is refused (exit 2, naming the pid), and the
first goes on unharmed; a lock a killed process left is taken over, and said."""

import json
import os
import subprocess
import sys
import time
import warnings

import pytest

from marjam.cli import main
from marjam.errors import InvalidInput, Notice
from marjam.runs.lock import LOCK_NAME, folder_lock

TINY_SCENARIO = "name: tiny\ntime: {slots: 12}\nvessel: {bank_size: 2}\n"
FAST = ["--envs", "4", "--eval-every", "128", "--eval-episodes", "1", "--learning-starts", "128", "--no-predictor",
        "--no-compare"]


def _marjam(*argv):
    """`marjam ARGV` started as another process (its output kept for the failure message)."""
    return subprocess.Popen([sys.executable, "-m", "marjam.cli", *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _held_by(process, folder, timeout=120):
    """Wait until `process` holds `folder`'s lock."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        lock = folder / LOCK_NAME
        if lock.is_file() and f"pid={process.pid}\n" in lock.read_text():
            return
        if process.poll() is not None:
            pytest.fail(f"the first process ended before its lock was seen: {process.communicate()}")
        time.sleep(0.1)
    process.kill()
    pytest.fail(f"{folder} was not locked within {timeout} s")


def _finishes(process):
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err[-3000:]
    return out, err


def _refused(argv, capsys, process, folder):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert f"{folder} is in use by pid {process.pid} (since" in err, err
    return err


def test_a_held_lock_refuses_another_process_and_a_dead_holders_lock_is_taken_over(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from marjam.runs.lock import folder_lock\n"
                               f"with folder_lock({str(tmp_path)!r}, 'the folder'):\n"
                               "    print('held', flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(InvalidInput, match=rf"{tmp_path} is in use by pid {holder.pid} \(since "):
            with folder_lock(tmp_path, "the folder"):
                pass
    finally:
        holder.kill()
        holder.wait()
    # killed: the kernel dropped its flock, its text stays; the next writer takes the lock over and says so
    with pytest.warns(Notice, match=f"took over the lock of pid {holder.pid}"):
        with folder_lock(tmp_path, "the folder"):
            assert f"pid={os.getpid()}\n" in (tmp_path / LOCK_NAME).read_text()
            with folder_lock(tmp_path, "the folder"):  # re-entrant within a process
                pass
    assert (tmp_path / LOCK_NAME).read_text() == ""  # released: emptied, so the next taker has nothing to say
    with warnings.catch_warnings():
        warnings.simplefilter("error", Notice)
        with folder_lock(tmp_path, "the folder"):
            pass


@pytest.mark.slow
def test_a_second_experiment_on_a_running_experiments_folder_is_refused_and_the_first_finishes(tmp_path, capsys):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY_SCENARIO)
    (tmp_path / "exp.yaml").write_text(
        f"name: two\nscenarios: [{scenario}]\nalgorithms: [sac]\nbudgets: [1024]\npredictor: [false]\nseeds: [0]\n"
        "train: {envs: 4, learning_starts: 128, eval_every: 512, eval_episodes: 1}\n")
    out = tmp_path / "out"
    first = _marjam("experiment", tmp_path / "exp.yaml", "--out", out, "--workers", "1")
    _held_by(first, out)
    _refused(["experiment", tmp_path / "exp.yaml", "--out", out, "--workers", "1"], capsys, first, out)
    _finishes(first)
    (run,) = [f for f in out.iterdir() if f.is_dir()]
    record = json.loads((run / "run.json").read_text())  # the first's run, finished where it was, not cleared
    assert record["run"]["steps"] == 1024
    assert [json.loads(line)["env_steps"] for line in (run / "metrics.jsonl").read_text().splitlines()] == [512, 1024]

    # the report folder inside it: one writer too
    holder = _marjam("experiment", tmp_path / "exp.yaml", "--out", out)  # finished: skips its run, holds `out` only
    holder.communicate(timeout=120)
    report = out / "report"
    holder = subprocess.Popen([sys.executable, "-c", "import time; from marjam.runs.lock import folder_lock\n"
                               f"with folder_lock({str(report)!r}, 'the report folder'):\n"
                               "    print('held', flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        _refused(["report", out, "--no-upper-bound"], capsys, holder, report)
    finally:
        holder.kill()
        holder.wait()
    assert main(["report", str(out), "--no-upper-bound"]) == 0
    assert "took over the lock" in capsys.readouterr().err  # the killed holder's


@pytest.mark.slow
def test_a_second_train_into_a_running_run_folder_is_refused_even_with_overwrite(tmp_path, capsys):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY_SCENARIO)
    out = tmp_path / "run"
    first = _marjam("train", scenario, "--algo", "sac", "--steps", "1024", *FAST, "--out", out)
    _held_by(first, out)
    _refused(["train", scenario, "--algo", "sac", "--steps", "256", *FAST, "--out", out, "--overwrite"], capsys,
             first, out)
    _refused(["train", "--resume", "--out", out, "--steps", "2048"], capsys, first, out)
    _finishes(first)
    lines = [json.loads(line)["env_steps"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert lines == list(range(128, 1025, 128))  # the first's whole run, unharmed
    assert json.loads((out / "eval.json").read_text())["policy_env_steps"] > 0


@pytest.mark.slow
def test_a_second_tune_on_a_running_tuning_folder_is_refused(tmp_path, capsys):
    pytest.importorskip("optuna")
    out = tmp_path / "tune"
    tune = ["approach", "--algo", "sac", "--budget", "600", "--eval-every", "200", "--out", out]
    first = _marjam("tune", *tune, "--trials", "2")
    _held_by(first, out)
    _refused(["tune", *tune, "--trials", "3"], capsys, first, out)
    _finishes(first)
    assert (out / "best.yaml").is_file()
