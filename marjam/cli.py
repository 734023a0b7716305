"""The `marjam` command line (SPEC 12).

    marjam scenarios                      list the shipped scenarios
    marjam check FILE                     validate a scenario file and summarise it
    marjam run SCENARIO --policy NAME     evaluate an untrained policy (table, or --json)

Exit status: 0 success; 2 invalid input (a bad scenario file or name, a bad
flag: a one-paragraph message on stderr, no traceback); 1 any other failure
(a message on stderr; the traceback too when ``MARJAM_DEBUG=1``).

Each subcommand is one ``_add_<name>(subparsers)`` function that declares its
flags and sets ``func``, a function of the parsed arguments returning the
exit status; add a command by writing one and listing it in `COMMANDS`.
"""

import argparse
import json
import os
import sys
import traceback

from .evaluation import evaluate, format_results
from .policies import POLICIES, make_policy
from .scenario import ScenarioError, describe, load_scenario, shipped_scenarios

EXIT_OK, EXIT_FAILURE, EXIT_INVALID = 0, 1, 2


def _int_at_least(lowest):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {value}")
        return value

    parse.__name__ = f"integer >= {lowest}"
    return parse


def _weight(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


# --- scenarios -----------------------------------------------------------------


def _summary_line(scenario):
    patterns = ", ".join(e.pattern for e in scenario.eves)
    return (f"J = {len(scenario.bobs)} jammer(s), M = {scenario.n_eves} Eve(s) ({patterns}), "
            f"jamming {'on' if scenario.jamming else 'off'}, "
            f"{scenario.time.slots} slots x {scenario.time.slot_s:g} s")


def _scenarios(args):
    names = shipped_scenarios()
    width = max(map(len, names), default=0)
    for name in names:
        print(f"{name.ljust(width)}  {_summary_line(load_scenario(name))}")
    return EXIT_OK


def _add_scenarios(subparsers):
    p = subparsers.add_parser("scenarios", help="list the shipped scenarios",
                              description="List the scenarios shipped with marjam, one line each.")
    p.set_defaults(func=_scenarios)


# --- check ---------------------------------------------------------------------


def _check(args):
    print(describe(load_scenario(args.file)))
    return EXIT_OK


def _add_check(subparsers):
    p = subparsers.add_parser("check", help="validate a scenario file and summarise it",
                              description="Validate a scenario file (or shipped name) and print its summary.")
    p.add_argument("file", metavar="FILE", help="a scenario YAML file, or the name of a shipped scenario")
    p.set_defaults(func=_check)


# --- run -----------------------------------------------------------------------


def _run(args):
    scenario = load_scenario(args.scenario)
    if args.weights is not None:
        scenario = scenario.with_weights(*args.weights)
    policy, scenario = make_policy(args.policy, scenario, seed=args.seed)
    results = evaluate(scenario, policy, episodes=args.episodes, seed=args.seed, progress=True)
    if args.json:
        print(json.dumps(results, allow_nan=False))
    else:
        print(format_results(results))
    return EXIT_OK


def _add_run(subparsers):
    p = subparsers.add_parser(
        "run", help="evaluate an untrained policy on a scenario",
        description="Run K episodes of a policy (episode k seeded SEED + k) and report the SPEC 12 metrics.")
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario name or a scenario YAML file")
    p.add_argument("--policy", required=True, choices=sorted(POLICIES),
                   help="random: uniform actions; hover: no movement, budget spread evenly; "
                        "nojam: hover with the jammers absent")
    p.add_argument("--episodes", type=_int_at_least(1), default=10, metavar="K", help="episodes (default 10)")
    p.add_argument("--seed", type=_int_at_least(0), default=1000, metavar="S",
                   help="seed of the first episode (default 1000)")
    p.add_argument("--weights", type=_weight, nargs=2, metavar=("W1", "W2"),
                   help="reward weights w_secrecy w_energy, overriding the scenario's")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    p.set_defaults(func=_run)


COMMANDS = [_add_scenarios, _add_check, _add_run]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="marjam", description="Secure maritime communication with UAV jammers: simulator and tools.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(subparsers)
    return parser


def _one_paragraph(message):
    return " ".join(str(message).split())


def main(argv=None):
    """Parse `argv` (default: `sys.argv[1:]`), run the command, return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse: --help (0) or a bad flag (2), its message already printed
        return exit_.code if isinstance(exit_.code, int) else EXIT_OK
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"marjam: {_one_paragraph(exc)}", file=sys.stderr)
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


if __name__ == "__main__":
    sys.exit(main())
