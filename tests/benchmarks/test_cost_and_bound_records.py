"""The cost-curve and upper-bound benchmarks: the 20 x 20 scenario the cost curve builds is a
valid one, and benchmarks/README.md quotes their committed records as they are."""

import importlib.util
import json
from pathlib import Path

from marjam.scenario import scenario_from_dict

ROOT = Path(__file__).parents[2]
README = (ROOT / "benchmarks" / "README.md").read_text()


def _module(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_cost_curves_20_by_20_scenario_is_valid_and_grows_extended_10x10():
    s = _module("cost_curve").scenario_of(20)
    assert (len(s.bobs), s.n_eves) == (20, 20)
    assert scenario_from_dict(s.to_dict()) == s  # every field within its bounds, every cross-check passed
    assert len({b.box for b in s.bobs}) == 20
    for bob, eve in zip(s.bobs, s.eves):
        assert all(lo <= x <= hi for x, lo, hi in zip(eve.start, bob.box.min, bob.box.max))


def test_the_readme_quotes_the_cost_curve_record():
    cost_curve = _module("cost_curve")
    rows = json.loads((ROOT / "benchmarks" / "records" / "cost_curve.json").read_text())["rows"]
    assert cost_curve.markdown(rows) in README


def test_the_readme_quotes_the_upper_bound_records():
    for name in ("extended", "approach", "retreat"):
        record = json.loads((ROOT / "benchmarks" / "records" / "upper_bound" / f"{name}.json").read_text())
        alone = " / ".join(f"{s['bound']:.2f}" for s in record["single"])
        whose = record["whose"]
        assert whose["same_tracks"]
        row = [line for line in README.splitlines() if line.startswith(f"| {name} | ") and alone in line]
        assert len(row) == 1, name
        assert f"{whose['heuristic']:.2f} / {whose['random']:.2f}" in row[0]
