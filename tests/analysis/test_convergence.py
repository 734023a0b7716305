"""The flattening rule a budget is chosen by (`marjam.analysis.convergence`)."""

from types import SimpleNamespace

import numpy as np
import pytest

from marjam.analysis import convergence


def _curve(values, budget):
    step = budget // len(values)
    return [{"env_steps": step * (i + 1), "eval": {"total_reward": {"mean": v}}} for i, v in enumerate(values)]


def test_the_quarters_are_the_evaluations_in_the_third_and_last_quarter_of_the_budget():
    curve = _curve([0, 10, 20, 30, 100, 110, 200, 210], 8000)  # evaluations at 1000 ... 8000
    assert convergence.quarter_means(curve, 8000) == (105.0, 205.0)  # (4000, 6000] and (6000, 8000]
    assert convergence.quarter_means(curve[:5], 8000) == (100.0, None)


@pytest.mark.parametrize("third, last, curve", [(100, 104.9, "flattened"), (100, 105.1, "rising"),
                                                (100, 95.1, "flattened"), (100, 50, "falling"),
                                                (-100, -96, "flattened"), (-100, -94, "rising"),
                                                (-100, -106, "falling")])
def test_a_group_has_flattened_where_its_last_quarter_changes_under_five_percent_up_or_down(monkeypatch, third,
                                                                                           last, curve):
    runs = [SimpleNamespace(curve=_curve([0, 0, third, last], 4000)) for _ in range(3)]
    planner = [SimpleNamespace(curve=[])]
    monkeypatch.setattr(convergence, "groups", lambda results: {("approach", "SAC", 0.6, 0.4, 4000): runs,
                                                                ("approach", "Hover", 0.6, 0.4, None): planner})
    (row,) = convergence.convergence_rows([])
    assert (row["third_quarter"], row["last_quarter"], row["seeds"]) == pytest.approx((third, last, 3))
    assert row["change"] == pytest.approx((last - third) / abs(third))
    assert row["curve"] == curve and row["flattened"] is (curve == "flattened")
    cell = {"flattened": "| yes |", "rising": "| **no** (rising) |", "falling": "| no (falling) |"}[curve]
    assert cell in convergence.convergence_markdown([row])


def test_the_last_observation_held_is_each_eves_latest_sighting_strictly_before_the_slot():
    from marjam.analysis.figures import last_observed

    estimate = np.arange(5 * 2 * 3, dtype=float).reshape(5, 2, 3)  # slot t, Eve m: a distinct point each
    observed = np.array([[False, True], [True, False], [False, False], [True, False], [False, False]])
    held = last_observed(estimate, observed)
    assert np.isnan(held[:2, 0]).all() and np.isnan(held[0, 1]).all()  # before the first sighting: none
    assert (held[2, 0] == estimate[1, 0]).all() and (held[3, 0] == estimate[1, 0]).all()  # not its own slot's
    assert (held[4, 0] == estimate[3, 0]).all() and (held[1:, 1] == estimate[0, 1]).all()
