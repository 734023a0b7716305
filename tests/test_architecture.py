"""The package's shape, in one place: no alias modules, the import-linter contracts in
pyproject.toml hold (CI runs `lint-imports` too), and what some modules load when imported."""

import ast
import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "marjam"


def _sources():
    return sorted(PACKAGE.rglob("*.py"))


def test_no_module_is_an_alias_of_another():
    aliases = [str(path.relative_to(ROOT)) for path in _sources() if "sys.modules[__name__]" in path.read_text()]
    assert aliases == []


def test_what_a_run_is_loads_without_torch():
    code = ("import sys, marjam.runs.methods, marjam.runs.settings, marjam.runs.grid, marjam.experiments.schema; "
            "print('torch' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["False"], done.stderr


def test_the_figures_take_their_colours_from_the_palette_not_from_the_rerun_module():
    code = "import sys, marjam.viz.figure; print('marjam.viz.rerun' in sys.modules, 'rerun' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["False", "False"], done.stderr


@pytest.mark.skipif(shutil.which("lint-imports") is None, reason="import-linter is a test extra")
def test_the_import_contracts_hold():
    done = subprocess.run(["lint-imports"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "0 broken" in done.stdout


MAX_POSITIONAL_PARAMETERS = 10


def _positional_parameters(function):
    """Names of a function's positional parameters (positional-only and ordinary), less a leading
    `self` or `cls`; keyword-only parameters and *args are not counted."""
    names = [a.arg for a in function.args.posonlyargs + function.args.args]
    return names[1:] if names[:1] in (["self"], ["cls"]) else names


def test_no_function_takes_more_than_ten_positional_parameters():
    """Longer lists are grouped into named tuples or dataclasses (as `marjam.sim.kernel` does)."""
    offenders = []
    for path in _sources():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                count = len(_positional_parameters(node))
                if count > MAX_POSITIONAL_PARAMETERS:
                    name = getattr(node, "name", "<lambda>")
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} {name} ({count})")
    assert offenders == [], "more than ten positional parameters:\n" + "\n".join(offenders)


def test_every_training_setting_has_a_flag_and_says_whether_a_grid_varies_it():
    import argparse

    from marjam.cli import build_parser
    from marjam.experiments import Grid
    from marjam.runs.settings import NOT_A_GRID_KEY, field_help, flag, train_fields

    train = next(a for a in build_parser()._subparsers._group_actions
                 if isinstance(a, argparse._SubParsersAction)).choices["train"]
    options = {option: action.dest for action in train._actions for option in action.option_strings}
    grid_keys = {f.name for f in dataclasses.fields(Grid)}
    for f in train_fields():
        assert options.get(flag(f)) == f.name, f"{f.name}: no `marjam train` flag sets it"
        assert "grid" in f.metadata, f"{f.name}: declare its grid key, or NOT_A_GRID_KEY"
        assert f.metadata["grid"] is NOT_A_GRID_KEY or f.metadata["grid"] in grid_keys, f.name
        assert field_help()[f.name], f"{f.name}: its docstring is its help"


def _algo_names_compared_in(path):
    """String constants a module compares with an `algo` (``run.algo == "sac"``, ``algo in ("a", "b")``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        if not any(isinstance(s, ast.Attribute) and s.attr == "algo" or isinstance(s, ast.Name) and s.id == "algo"
                   for s in sides):
            continue
        for side in sides:
            for constant in ast.walk(side):
                if isinstance(constant, ast.Constant) and isinstance(constant.value, str):
                    found.add(constant.value)
    return found


def test_every_method_name_the_report_experiments_and_tuning_use_is_registered():
    from marjam.analysis import claims, figures
    from marjam.learning.algorithms import ALGORITHMS
    from marjam.policies import POLICIES
    from marjam.runs.methods import METHODS, names
    from marjam.tuning import SEARCH_SPACES

    named = {*claims.BASELINES, *claims.LEARNED_BASELINES, *claims.LOWEST_ENERGY.values(), *SEARCH_SPACES,
             *(algo for algo, _ in figures.ABLATION), *(a for _, algos in figures.CONVERGENCE_PANELS for a in algos)}
    for path in [*(PACKAGE / "analysis").rglob("*.py"), *(PACKAGE / "experiments").rglob("*.py"),
                 PACKAGE / "tuning.py"]:
        named |= _algo_names_compared_in(path)
    assert named - set(METHODS) == set()
    assert set(ALGORITHMS) == set(names("learner"))  # marjam's trainer runs exactly the learners
    assert set(names("planner")) <= set(POLICIES)
