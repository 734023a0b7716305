"""Position RMSE of the Eve estimators (paper V-C): the LSTM predictor against last-observed and Kalman.

    python benchmarks/predictor_rmse.py
    python benchmarks/predictor_rmse.py --markdown
    python benchmarks/predictor_rmse.py --episodes-train 100 --episodes-test 20 --scenarios approach,retreat

Each scenario trains its own predictor on its own Eves and is scored on held-out
episodes; see `marjam.learning.predictor.baselines.rmse_report`, beside the two baselines.
"""

import argparse
import sys
import time

import torch

from marjam.learning.predictor.baselines import rmse_report

COLUMNS = [("pattern", "pattern"), ("scenario", "scenario"), ("estimator", "estimator"),
           ("rmse_all_m", "RMSE all rows (m)"), ("rmse_unseen_m", "RMSE unseen rows (m)"),
           ("rmse_unseen_tracked_m", "RMSE unseen, tracked (m)"), ("samples", "samples"),
           ("samples_unseen", "unseen")]


def cell(value):
    return f"{value:.2f}" if isinstance(value, float) else str(value)


def table(rows, markdown):
    header = [title for _, title in COLUMNS]
    body = [[cell(row[key]) for key, _ in COLUMNS] for row in rows]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in body])
    widths = [max(len(h), *(len(r[i]) for r in body)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*header), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in body])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default="approach,retreat,random_walk,extended",
                        help="comma-separated scenario names or paths (a static-Eve variant of the first is added)")
    parser.add_argument("--episodes-train", type=int, default=200)
    parser.add_argument("--episodes-test", type=int, default=50)
    parser.add_argument("--epochs", type=int, default=20, help="training passes over the windows")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-static", action="store_true", help="leave out the static-Eve variant")
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = rmse_report(tuple(args.scenarios.split(",")), episodes_train=args.episodes_train,
                       episodes_test=args.episodes_test, seed=args.seed, epochs=args.epochs,
                       include_static=not args.no_static)
    print(table(rows, args.markdown))
    print(f"\n{len(rows)} rows in {time.perf_counter() - start:.0f} s (torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads)", file=sys.stderr)
    lstm_loses = [(r["pattern"], r["scenario"]) for r in rows if r["estimator"] == "lstm" and any(
        o["rmse_unseen_m"] <= r["rmse_unseen_m"] for o in rows
        if o["estimator"] == "last_observed" and (o["pattern"], o["scenario"]) == (r["pattern"], r["scenario"]))]
    if lstm_loses:
        print(f"the LSTM does not beat last-observed on unseen rows for {lstm_loses}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
