"""The batched simulator's threaded kernels on numba's OpenMP layer against its work queue (the
default since 1763c0a), side by side: each layer in a fresh process (numba fixes its layer at the
first threaded call), the two alternating `--rounds` times, each measurement the best of
`--repeat` windows of `--seconds` (`env_throughput.py`'s `measure` and subject).  Prints the
CPU-seconds other processes took meanwhile: the threaded figures collapse when others take a core.

    python benchmarks/threading_layers.py [--batch-sizes 1024,8192] [--rounds 2] [--seconds 2]
"""

import argparse
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import busy_cpu_seconds, fmt_rate, marjam_batched, measure  # noqa: E402

LAYERS = ("omp", "workqueue")


def child(batch, seconds, repeat):
    """Env steps per second of the batched simulator on `approach` at `batch` copies, in this process."""
    import numba

    step, warmup, per_call = marjam_batched("approach", batch)
    rate = measure(step, seconds, warmup_calls=warmup, repeat=repeat) * per_call
    print(numba.threading_layer(), rate)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch-sizes", default="1024,8192", help="comma-separated B (default 1024,8192)")
    parser.add_argument("--rounds", type=int, default=2, help="times each layer is measured (default 2)")
    parser.add_argument("--seconds", type=float, default=2.0, help="seconds per window (default 2)")
    parser.add_argument("--repeat", type=int, default=3, help="windows per measurement, the best kept (default 3)")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return child(args.child, args.seconds, args.repeat)
    print(f"| B | round | {' | '.join(LAYERS)} |\n|---:|---:|{'---:|' * len(LAYERS)}")
    before = busy_cpu_seconds()
    for batch in (int(b) for b in args.batch_sizes.split(",")):
        for round_ in range(1, args.rounds + 1):
            rates = []
            for layer in LAYERS:
                out = subprocess.run([sys.executable, __file__, "--child", str(batch), "--seconds", str(args.seconds),
                                      "--repeat", str(args.repeat)], env=os.environ | {"NUMBA_THREADING_LAYER": layer},
                                     check=True, capture_output=True, text=True).stdout.split()
                if out[0] != layer:
                    raise SystemExit(f"asked numba for the {layer} layer, got {out[0]}")
                rates.append(fmt_rate(float(out[1])))
            print(f"| {batch:,} | {round_} | {' | '.join(rates)} |")
    after = busy_cpu_seconds()
    if before and after:
        # the children's CPU is this script's own; what else the machine did is the rest
        own = sum(os.times()[2:4])
        others = max(0.0, after[0] - before[0] - own)
        print(f"\nother processes used {others:.1f} CPU-s in {after[2] - before[2]:.0f} s "
              f"({100 * others / ((after[2] - before[2]) * os.cpu_count()):.0f}% of {os.cpu_count()} cores); "
              f"env steps per second, the best of {args.repeat} windows of {args.seconds:g} s")


if __name__ == "__main__":
    main()
