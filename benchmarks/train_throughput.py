"""Training throughput: env steps per second of SAC and SAC-CVAE with one gradient update per env step.

    python benchmarks/train_throughput.py [--steps 2000] [--envs 8] [--scenarios approach,extended] [--markdown]

Each measurement is a real `marjam.learning.Trainer` run: [256, 256] networks,
batch 128, one update per env step (summed over the copies), the LSTM Eve
predictor on (its own training, before the timer, is not counted), the
per-agent actor layout.  The trainer first collects its random warm-up
transitions (not timed), then runs `--steps` env steps with updates; the time
of the closing evaluation is measured separately and subtracted.
"""

import argparse
import datetime
import platform
import time

import torch

from marjam.learning import Trainer, TrainConfig

WARMUP = 512


def measure(scenario, algo, steps, envs, actor, threads):
    config = TrainConfig(algo=algo, steps=WARMUP, envs=envs, actor=actor, threads=threads, learning_starts=WARMUP,
                         eval_every=10**9, eval_episodes=2, predictor_episodes=20, predictor_epochs=5)
    trainer = Trainer(scenario, config, progress=False)
    trainer.train()  # the random warm-up: no updates
    start = time.perf_counter()
    trainer.evaluate(episodes=2)
    evaluation_s = time.perf_counter() - start
    trainer.config.steps = WARMUP + steps
    start = time.perf_counter()
    trainer.train()
    elapsed = time.perf_counter() - start - evaluation_s
    return (trainer.env_steps - WARMUP) / elapsed, trainer.agent.updates


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="timed env steps per measurement (default 2000)")
    parser.add_argument("--envs", type=int, default=8, help="copies stepped at once (default 8)")
    parser.add_argument("--scenarios", default="approach,extended")
    parser.add_argument("--actor", default="per-agent", choices=("per-agent", "joint"))
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1, as the trainer)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    for scenario in args.scenarios.split(","):
        for algo in ("sac", "sac-cvae"):
            rate, updates = measure(scenario, algo, args.steps, args.envs, args.actor, args.threads)
            rows.append((algo, scenario, f"{rate:,.1f}", f"{1e3 / rate:.2f}", f"{updates:,}"))
            print(f"  {algo} on {scenario}: {rate:,.1f} env steps/s", flush=True)
    header = ("algorithm", "scenario", "env steps/s", "ms per env step", "updates")
    print(f"date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; "
          f"{platform.processor() or platform.machine()}; torch {torch.__version__}, {args.threads} thread(s); "
          f"{args.envs} copies, {args.actor} actors, batch 128, [256, 256], 1 update per env step")
    if args.markdown:
        print("| " + " | ".join(header) + " |")
        print("| --- | --- | ---: | ---: | ---: |")
        for row in rows:
            print("| " + " | ".join(row) + " |")
    else:
        widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
        for row in [header] + rows:
            print("  ".join(c.ljust(w) for c, w in zip(row, widths)))


if __name__ == "__main__":
    main()
