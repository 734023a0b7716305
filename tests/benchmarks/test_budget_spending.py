"""benchmarks/budget_spending.py: where in the episode a policy spends its power budget, read from
the recorded episodes, on planners whose spending is known."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from marjam.policies import make_policy
from marjam.scenario import load_scenario

ROOT = Path(__file__).parents[2]
spec = importlib.util.spec_from_file_location("budget_spending", ROOT / "benchmarks" / "budget_spending.py")
budget_spending = importlib.util.module_from_spec(spec)
spec.loader.exec_module(budget_spending)


def _spending(name, parts=10):
    policy, scenario = make_policy(name, load_scenario("budget"), seed=0)
    return budget_spending.spending(scenario, policy, episodes=2, seed=3000, parts=parts)


def test_hover_spreads_its_budget_evenly_and_keeps_half_of_it_half_way():
    result = _spending("hover", parts=5)
    assert result["agents"] == ["alice", "bob_0"]
    assert result["power_mw"].shape == (5, 2)
    np.testing.assert_allclose(result["power_mw"], 4.0)  # 400 mW over 100 slots
    np.testing.assert_allclose(result["left_mw"], 200.0)
    assert result["violations"].sum() == 0
    np.testing.assert_allclose(result["cumulative_mw"][-1], 400.0)


def test_greedy_spends_alices_budget_early_and_pays_the_rate_penalty_late():
    result = _spending("greedy")
    alice = result["power_mw"][:, 0]
    assert alice[:3].sum() * 10 == pytest.approx(400.0, abs=5.0)  # all but a few mW in the first 30 slots
    assert result["left_mw"][0] == pytest.approx(0.0, abs=1e-6)
    assert result["violations"][:2].sum() == 0 and (result["violations"][4:] == 10).all()  # every late slot


def test_the_script_prints_a_row_per_uav_and_draws_the_spending(tmp_path, capsys):
    budget_spending.main(["--policy", "hover", "--episodes", "1", "--parts", "4", "--plot", str(tmp_path / "s.png")])
    out = capsys.readouterr().out
    assert "| hover, alice | 4.0 | 4.0 | 4.0 | 4.0 | 200 |" in out
    assert "| hover, MU-rate violations (slots) | 0.0 | 0.0 | 0.0 | 0.0 | 0.0 in all |" in out
    assert (tmp_path / "s.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, words", [(["--parts", "0"], "at least 1"),
                                         (["--parts", "101", "--episodes", "1"], "more parts than the episode's 100 slots"),
                                         (["--policy", "nosuch"], "unknown policy 'nosuch'")])
def test_bad_arguments_exit_2_and_say_what_is_wrong(argv, words, capsys):
    with pytest.raises(SystemExit) as exit_:
        budget_spending.main(argv)
    assert exit_.value.code == 2 and words in capsys.readouterr().err
