"""The `marjam` command line.

    marjam scenarios                      list the shipped scenarios
    marjam check FILE                     validate a scenario file and summarise it
    marjam run SCENARIO --policy NAME     evaluate an untrained policy (table, or --json)
    marjam train SCENARIO --algo ALGO     train sac-cvae, sac, ddpg, td3 or ppo, then compare with random and hover
    marjam eval CHECKPOINT | --policy P   evaluate a checkpoint (or a named policy) by the evaluation protocol
    marjam replay FILE_OR_DIR             log stored episodes to rerun, or draw them (--png, --video)
    marjam experiment FILE                run a grid of training runs, resuming where it stopped
    marjam report RESULTS_DIR             tables and figures from an experiment's runs
    marjam tune SCENARIO --algo ALGO      tune a learner's settings with Optuna into a config file (train --config)

Exit status: 0 success; 2 invalid input (a bad scenario, experiment or config
value, a bad or corrupt file, a bad flag: any `marjam.errors.InvalidInput`, a
one-paragraph message on stderr naming the file and key, no traceback); 1 any
other failure (a message on stderr; the traceback too when ``MARJAM_DEBUG=1``).

Each subcommand is a module of this package with one ``add_<name>(subparsers)``
function that declares its flags and sets ``func``, a function of the parsed
arguments returning the exit status; add a command by writing one and listing
it in `COMMANDS`.
"""

import argparse
from importlib.metadata import version
import os
import sys
import traceback
import warnings

from ..errors import InvalidInput, Notice
from .common import EXIT_FAILURE, EXIT_INVALID, EXIT_OK
from .evaluate import add_eval
from .experiment import add_experiment
from .replay import add_replay
from .report import add_report
from .run import add_run
from .scenarios import add_check, add_scenarios
from .train import add_train
from .tune import add_tune

COMMANDS = [add_scenarios, add_check, add_run, add_train, add_eval, add_replay, add_experiment, add_report, add_tune]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="marjam", description="Secure maritime communication with UAV jammers: simulator and tools.")
    parser.add_argument("--version", action="version", version=f"marjam {version('marjam')}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(subparsers)
    return parser


def _one_paragraph(message):
    return " ".join(str(message).split())


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """marjam's own warnings (`marjam.errors.Notice`: a file read without a checksum, a missing
    optional extra) as one line, not a source location."""
    if issubclass(category, Notice):
        print(f"marjam: warning: {_one_paragraph(message)}", file=sys.stderr)
    else:
        _default_show_warning(message, category, filename, lineno, file, line)


_default_show_warning = warnings.showwarning


def main(argv=None):
    """Parse `argv` (default: `sys.argv[1:]`), run the command, return the exit status."""
    warnings.showwarning = _show_warning
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse: --help (0) or a bad flag (2), its message already printed
        return exit_.code if isinstance(exit_.code, int) else EXIT_OK
    try:
        return args.func(args)
    except InvalidInput as exc:  # a bad scenario, config, file or flag (marjam.errors)
        for problem in str(exc).split("\n"):  # a file's several errors (marjam.validation): one line each
            print(f"marjam: {_one_paragraph(problem)}", file=sys.stderr)
        return EXIT_INVALID
    except BrokenPipeError:  # stdout closed early (`marjam scenarios | head -1`): stop quietly
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        except (OSError, ValueError):
            pass
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("marjam: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the command line's last line of defence
        if os.environ.get("MARJAM_DEBUG") == "1":
            traceback.print_exc()
        print(f"marjam: error: {type(exc).__name__}: {_one_paragraph(exc)}", file=sys.stderr)
        return EXIT_FAILURE


