"""`marjam report RESULTS_DIR`: tables and figures from an experiment's runs."""

import sys

from .common import EXIT_OK, int_at_least


def _report(args):
    from ..analysis.report import build_report, summary_lines
    from ..analysis.results import unfinished_runs

    report = build_report(args.results, upper_bounds=not args.no_upper_bound, workers=args.workers,
                          page=args.page, bound_iterations=args.upper_bound_iterations, notes=args.notes)
    print("\n".join(summary_lines(report)))
    for copy, kept in report.copies.items():
        print(f"  ({copy}: a copy of {kept}, the same recorded run: counted once)", file=sys.stderr)
    unfinished = unfinished_runs(report.results_dirs)
    if unfinished:
        print(f"  ({len(unfinished)} run folder(s) without run.json, killed or still running, not reported: "
              f"{', '.join(folder.name for folder in unfinished[:3])}{' ...' if len(unfinished) > 3 else ''})",
              file=sys.stderr)
    for name, why in report.skipped.items():
        print(f"  (no {name} figure: {why})", file=sys.stderr)
    return EXIT_OK


def add_report(subparsers):
    p = subparsers.add_parser(
        "report", help="aggregate an experiment's runs into tables (CSV, Markdown) and figures (PNG)",
        description="Read every finished run under RESULTS_DIR and write RESULTS_DIR/report/: the summary table "
                    "(mean and 95%% confidence interval over seeds per scenario, method, weights and budget), "
                    "the paper's claims checked, Pareto fronts and hypervolumes, the gap to the offline upper "
                    "bound, one PNG per figure (the paper's Figs. 3-11, the ablation, the predictor's error, "
                    "layouts) and RESULTS.md, all of it on one page with a caption per figure.  Prints a short "
                    "summary: the runs read, each scenario's best method and floors, the claims counted, and "
                    "the files written.")
    p.add_argument("results", metavar="RESULTS_DIR", nargs="+",
                   help="a folder `marjam experiment` wrote; several are read as one (a run two hold is "
                        "counted once), the report written into the first")
    p.add_argument("--no-upper-bound", action="store_true",
                   help="skip computing the offline upper bounds the runs lack (those already computed are kept)")
    p.add_argument("--workers", type=int_at_least(1), metavar="W",
                   help="upper bounds computed at once (default: one per CPU)")
    p.add_argument("--upper-bound-iterations", type=int_at_least(1), metavar="N",
                   help="L-BFGS-B iterations of each warm start of an upper bound (default 1000)")
    p.add_argument("--page", metavar="FILE.md",
                   help="also write the results page there, its figures copied into a folder beside it "
                        "(docs/RESULTS.md: docs/results/)")
    p.add_argument("--notes", metavar="FILE.md", help="a Markdown file of your own reading of the results, "
                                                       "appended to the results page")
    p.set_defaults(func=_report)


