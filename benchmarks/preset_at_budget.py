"""The paper preset against the defaults at the paper's budget (issue 14): SAC-CVAE trained to
4 x 10^5 env steps with each, on the same seeds, and the policies they end with compared on
the test episodes by the evaluation protocol's rule.

    python benchmarks/preset_at_budget.py run [--scenario approach] [--steps 400000]
                                              [--subjects defaults,paper] [--seeds 0,1,2] [--workers 1]
    python benchmarks/preset_at_budget.py report     # the table (Markdown), the verdict, the figure

**The subjects** are the time-to-quality benchmark's (``time_to_quality.py``): marjam SAC-CVAE on
the defaults, and on ``--preset paper`` (one update of batch 128 per env step, 8 copies, the last
policy).  Each trains for the whole budget, with no cap and no early stop, evaluating every 2,000
env steps on the validation seeds (10 episodes from 2000, the trainer's defaults); the policy each
ends with (the defaults: its best validation evaluation; the preset: its last) is evaluated on the
test seeds 1000-1009.

**The verdict**: the preset is **above** the defaults when, over the seeds, the mean of its
seeds' test means exceeds the defaults' by more than 10% of |theirs| and by more than two
standard errors of the difference (the evaluation protocol's rule, over seeds as ``docs/RESULTS.md``'s claims
read it).  The target: not above.  The report reads the rule the other way too (the defaults above
the preset), since "not above" alone leaves open whether the two are level.

**Records** (compact, committed): ``benchmarks/records/preset_at_budget/SCENARIO-SUBJECT-nSTEPS-seedS.json``,
one per finished run, with its validation curve and its test evaluation.  `run` skips the runs it
has records of, so a benchmark stopped part-way resumes on any machine; a run stopped mid-way
starts again (a paper-preset run took 109 to 116 minutes on one core of the development machine).
"""

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import time_to_quality  # noqa: E402  (the benchmarks folder is not a package)

RECORDS = Path(os.environ.get("MARJAM_PAB_RECORDS") or Path(__file__).resolve().parent / "records" / "preset_at_budget")
"""Where the records are: the committed folder (``MARJAM_PAB_RECORDS`` names another, for a trial)."""
FIGURE = Path(__file__).resolve().parent / "preset_at_budget.png"
SUBJECTS = {"defaults": time_to_quality.SUBJECTS["sac-cvae"], "paper": time_to_quality.SUBJECTS["sac-cvae-paper"]}
EVAL_EVERY = 2_000
METRICS = ("total_reward", "total_secrecy_rate")
TARGET_SEEDS = 3
"""Seeds each subject needs before the verdict decides the issue's target."""


def record_path(scenario, subject, steps, seed):
    return RECORDS / f"{scenario}-{subject}-n{steps}-seed{seed}.json"


def one(subject_name, scenario, steps, seed):
    """Train one subject on one seed for the whole budget (this process), and write its record."""
    from marjam.files import write_json
    from marjam.learning.trainer import Trainer

    started = time.time()
    config, algo_config = time_to_quality.marjam_settings(SUBJECTS[subject_name], seed, scenario)
    config = dataclasses.replace(config, steps=steps, eval_every=EVAL_EVERY)
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer(scenario, config, algo_config=algo_config, out=Path(folder) / "run", progress=False)
        final = trainer.train()
    write_json(record_path(scenario, subject_name, steps, seed), {
        "subject": subject_name, "label": SUBJECTS[subject_name].label, "scenario": scenario, "steps": steps,
        "seed": seed, "final_policy": config.final_policy, "final_policy_env_steps": final["policy_env_steps"],
        "curve": [{"env_steps": line["env_steps"], "wall_s": line["wall_s"],
                   "total_reward": line["eval"]["total_reward"]["mean"]} for line in trainer.metrics],
        "test": {name: final["metrics"][name] for name in METRICS},
        "test_per_episode": [episode["total_reward"] for episode in final["per_episode"]],
        "total_s": round(time.time() - started, 2), **time_to_quality.machine()})


def run(args):
    """Every missing record, each in a process of its own, `--workers` at a time, a seed of every
    subject before the next seed of any (so that a benchmark stopped part-way has them side by side)."""
    todo = [(name, seed) for seed in map(int, args.seeds.split(",")) for name in args.subjects.split(",")
            if not record_path(args.scenario, name, args.steps, seed).is_file()]
    unknown = sorted({name for name, _ in todo} - set(SUBJECTS))
    if unknown:
        sys.exit(f"unknown subject(s) {', '.join(unknown)}: the subjects are {', '.join(SUBJECTS)}")

    def train(job):
        name, seed = job
        print(f"{args.scenario} {name} seed {seed}, {args.steps:,} env steps ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, __file__, "one", name, args.scenario, str(args.steps), str(seed)],
                       check=True, env={**os.environ, "MARJAM_PAB_RECORDS": str(RECORDS)})

    with ThreadPoolExecutor(args.workers) as pool:
        list(pool.map(train, todo))


def _records():
    from marjam.files import read_json

    return [read_json(path, "preset-at-budget record") for path in sorted(RECORDS.glob("*-seed*.json"))]


def verdicts(runs_by_subject):
    """{metric: (the preset above the defaults?, the defaults above the preset?, the preset's mean,
    the defaults' mean)} over the seeds both subjects have (the same seeds, the same budget).  Both
    directions, since "not above" alone does not say whether the two are level or the preset below."""
    from marjam.analysis.claims import seed_summary
    from marjam.evaluation import is_above

    seeds = sorted(set.intersection(*({r["seed"] for r in runs} for runs in runs_by_subject.values())))
    paper, defaults = ([r for r in runs_by_subject[name] if r["seed"] in seeds] for name in ("paper", "defaults"))
    out = {}
    for metric in METRICS:
        a, b = (seed_summary(runs, metric, lambda r, m=metric: r["test"][m]["mean"]) for runs in (paper, defaults))
        out[metric] = (is_above(a, b, metric), is_above(b, a, metric), a["metrics"][metric]["mean"],
                       b["metrics"][metric]["mean"])
    return seeds, out


def report(args):
    by = {}
    for r in _records():
        by.setdefault((r["scenario"], r["steps"]), {}).setdefault(r["subject"], []).append(r)
    for (scenario, steps), subjects in sorted(by.items()):
        print(f"\n**{scenario}, {steps:,} env steps**: the test seeds' mean total reward (no unit) and total "
              "secrecy rate (bit/s/Hz) of the policy each run ends with\n")
        print("| subject | seed | policy from env step | total reward | total secrecy (bit/s/Hz) | last 5 validation "
              "evaluations, mean | wall-clock (min) |\n|---|---|---|---|---|---|---|")
        for name in SUBJECTS:
            for r in sorted(subjects.get(name, []), key=lambda r: r["seed"]):
                tail = [p["total_reward"] for p in r["curve"][-5:]]
                print(f"| {r['label']} | {r['seed']} | {r['final_policy_env_steps']:,} ({r['final_policy']}) | "
                      f"{r['test']['total_reward']['mean']:.1f} | {r['test']['total_secrecy_rate']['mean']:.1f} | "
                      f"{sum(tail) / len(tail):.1f} | {r['total_s'] / 60:.1f} |")
        if set(SUBJECTS) <= set(subjects):
            seeds, out = verdicts(subjects)
            short = f"; the target reads {TARGET_SEEDS}" if len(seeds) < TARGET_SEEDS else ""
            print(f"\nOver seeds {', '.join(map(str, seeds))} (the evaluation protocol's rule, over seeds{short}):")
            for metric, (above, below, paper, defaults) in out.items():
                print(f"- {metric}: the preset's {paper:.1f} against the defaults' {defaults:.1f}: the preset "
                      f"**{'above' if above else 'not above'}** the defaults; the defaults "
                      f"**{'above' if below else 'not above'}** the preset")
    figure(by)


def figure(by):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marjam.analysis.figures import THOUSANDS
    from marjam.files import write_figure

    fig, axes = plt.subplots(1, len(by), figsize=(7 * len(by), 5), squeeze=False)
    colours = dict(zip(SUBJECTS, ("tab:blue", "tab:orange")))
    for ax, ((scenario, steps), subjects) in zip(axes[0], sorted(by.items())):
        for name, runs in subjects.items():
            for i, r in enumerate(sorted(runs, key=lambda r: r["seed"])):
                ax.plot([p["env_steps"] for p in r["curve"]], [p["total_reward"] for p in r["curve"]],
                        color=colours[name], lw=0.8, alpha=0.7, label=r["label"] if i == 0 else None)
        ax.xaxis.set_major_formatter(THOUSANDS)
        ax.set(title=f"{scenario}: SAC-CVAE to {steps:,} env steps", xlabel="env steps",
               ylabel="mean total reward, validation seeds (no unit)")
        ax.legend(fontsize=8)
    write_figure(fig, FIGURE, bbox_inches="tight")
    print(f"\nfigure: {FIGURE}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("run")
    p.add_argument("--scenario", default="approach")
    p.add_argument("--steps", type=int, default=400_000)
    p.add_argument("--subjects", default=",".join(SUBJECTS))
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--workers", type=int, default=1)
    p.set_defaults(func=run)
    p = commands.add_parser("report")
    p.set_defaults(func=report)
    p = commands.add_parser("one")
    p.add_argument("subject", choices=sorted(SUBJECTS))
    p.add_argument("scenario")
    p.add_argument("steps", type=int)
    p.add_argument("seed", type=int)
    p.set_defaults(func=lambda a: one(a.subject, a.scenario, a.steps, a.seed))
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
