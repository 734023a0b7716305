"""`marjam scenarios` (the shipped scenarios, a line each) and `marjam check FILE` (one validated and summarised)."""


from ..scenario import budget_note, describe, load_scenario, shipped_scenarios
from .common import EXIT_OK


def _summary_line(scenario):
    patterns = ", ".join(e.pattern for e in scenario.eves)
    return (f"J = {len(scenario.bobs)} jammer(s), M = {scenario.n_eves} Eve(s) ({patterns}), "
            f"jamming {'on' if scenario.jamming else 'off'}, "
            f"{scenario.time.slots} slots x {scenario.time.slot_s:g} s"
            + (f"; {budget_note(scenario)}" if scenario.budget_binds else ""))


def _scenarios(args):
    names = shipped_scenarios()
    width = max(map(len, names), default=0)
    for name in names:
        print(f"{name.ljust(width)}  {_summary_line(load_scenario(name))}")
    return EXIT_OK


def add_scenarios(subparsers):
    p = subparsers.add_parser("scenarios", help="list the shipped scenarios",
                              description="List the scenarios shipped with marjam, one line each.")
    p.set_defaults(func=_scenarios)


# --- check ---------------------------------------------------------------------


def _check(args):
    print(describe(load_scenario(args.file)))
    return EXIT_OK


def add_check(subparsers):
    p = subparsers.add_parser("check", help="validate a scenario file and summarise it",
                              description="Validate a scenario file (or shipped name) and print its summary.")
    p.add_argument("file", metavar="FILE", help="a scenario YAML file, or the name of a shipped scenario (a folder "
                                                "is never a scenario file: an approach/ here leaves the shipped "
                                                "approach meant)")
    p.set_defaults(func=_check)


