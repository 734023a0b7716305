"""Rerun every command whose output the README and its docs/ pages quote, and print it to paste.

    python benchmarks/readme_numbers.py [--only NAME ...] [--out DIR]

Each entry below names the page (README.md or a page under docs/) and the section of it, by its
heading, that quotes it, and what it quotes (tests/docs/test_readme.py checks that the page and the
heading exist).  The examples' docstrings quote only their own episode's scores, and
tests/docs/test_examples.py checks those against what each example prints, on every test run.  Run it (all of it, about 40 minutes on 2 cores with nothing else running)
whenever a change can move a quoted number: the model or its defaults, a learner, the trainer,
the evaluation, or the policies.  Run folders go under `--out` (default a fresh temporary
folder), so the README's own `runs/` is left alone.  The timings printed are wall-clock of this
machine; quote them with the machine's load.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# name: (page, the heading of the section that quotes it, what it quotes, the command)
QUOTED = {
    "main-job": ("README.md", "marjam", "the main job's table and training time, under the set-up commands",
                 "marjam train approach --steps 10000 --out {out}/main-job"),
    "extended-coordinating": ("README.md", "The multi-UAV scenario", "SAC that coordinates, beside the four floors",
                              "marjam train extended --algo sac --predictor --config experiments/configs/sac-coordinating.yaml"
                              " --steps 120000 --compare-with random,hover,heuristic,greedy --out {out}/extended-coordinating"),
    "floors": ("docs/training.md", "The methods", "heuristic, hover, random, greedy on the test seeds",
               "for p in heuristic hover random greedy; do marjam run approach --policy $p; done"),
    "budget-floors": ("docs/training.md", "Pacing a budget that binds", "the floors on the validation seeds",
                      "for p in hover random greedy heuristic; do marjam run budget --policy $p --seed 2000; done"),
    "budget-screen": ("docs/training.md", "Pacing a budget that binds", "the screen and its confirmation",
                      "marjam experiment experiments/budget.yaml --out {out}/budget && marjam report {out}/budget"),
    "result-50k": ("docs/training.md", "The trainer", "'Result on approach', and docs/replay.png",
                   "marjam train approach --algo sac-cvae --steps 50000 --seed 0 --out {out}/approach-50k"
                   " && marjam eval {out}/approach-50k --save-episodes {out}/approach-50k/episodes"
                   " && marjam replay {out}/approach-50k/episodes --seed 1000 --png {out}/replay.png"),
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(QUOTED), help="rerun only these (default: all)")
    parser.add_argument("--out", help="folder for the run folders (default: a new temporary folder)")
    args = parser.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="marjam-readme-"))
    out.mkdir(parents=True, exist_ok=True)
    for name in args.only or list(QUOTED):
        page, heading, what, command = QUOTED[name]
        command = command.format(out=out)
        print(f"\n=== {name}: {page}, \"{heading}\" ({what})\n$ {command}", flush=True)
        started = time.perf_counter()
        done = subprocess.run(command, shell=True)
        print(f"=== {name}: exit {done.returncode}, {time.perf_counter() - started:,.0f} s wall-clock", flush=True)
        if done.returncode != 0:
            return done.returncode
    return 0


if __name__ == "__main__":
    sys.exit(main())
