"""The shipped examples run as a user would run them."""

import subprocess
import sys
from pathlib import Path

import matplotlib.image
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run_example(name, *args):
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_quickstart_prints_slot_metrics_and_totals_and_draws_the_episode(tmp_path):
    png = tmp_path / "episode.png"
    out = run_example("quickstart.py", "--png", str(png))
    assert "total secrecy rate" in out and "bit/s/Hz" in out and " J" in out
    image = matplotlib.image.imread(png)
    assert image.shape[0] > 300 and image.shape[1] > 600
    assert image[..., :3].std() > 0.05  # not blank


def test_extended_example_prints_the_secrecy_of_every_eve():
    out = run_example("extended_scenario.py")
    assert all(f"eve_{m}" in out for m in range(3))
    assert "min" in out.lower()


@pytest.mark.slow
def test_decentralised_execution_example_runs_a_trained_checkpoint(tmp_path):
    from marjam.learning import TrainConfig, Trainer

    Trainer("approach", TrainConfig(steps=64, envs=4, learning_starts=32, eval_every=64, eval_episodes=1,
                                    predictor=False), out=tmp_path, progress=False).train()
    out = run_example("decentralised_execution.py", str(tmp_path))
    assert "total secrecy rate" in out and "slot 100" in out


@pytest.mark.slow
def test_sb3_sac_example_trains_and_prints_marjams_evaluation():
    out = run_example("train_sb3_sac.py", "--steps", "300", "--episodes", "2")
    assert "trained SAC for 300 steps" in out
    assert "policy sb3-sac: 2 episodes (seeds 1000-1001)" in out
    assert "total secrecy rate" in out and "bit/s/Hz" in out and "MU rate violations" in out


@pytest.mark.parametrize("name", ["quickstart.py", "extended_scenario.py"])
def test_what_an_examples_docstring_says_its_episode_scores_is_what_it_prints(name):
    """The docstring's "What to expect" numbers for the script's own episode (a total reward, a
    total or minimum total secrecy rate) are what the script prints, to the digit quoted."""
    import ast
    import re

    doc = " ".join(ast.get_docstring(ast.parse((EXAMPLES / name).read_text())).split())
    expected = re.findall(r"(?:total reward|total secrecy(?: rate)?) of (-?[\d,]+\.\d)", doc)
    assert len(expected) == 2, doc
    out = run_example(name)
    printed = [float(x.replace(",", "")) for x in re.findall(r"(?:total reward|total secrecy rate) (-?[\d,]+\.\d+)", out)]
    for quoted in expected:
        assert any(abs(value - float(quoted)) <= 0.05 for value in printed), (quoted, printed)
