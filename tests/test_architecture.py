"""The package's shape, in one place: no alias modules, and the import-linter contracts in
pyproject.toml hold (CI runs `lint-imports` too)."""

import ast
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
