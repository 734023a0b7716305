"""Time to quality: the wall-clock from a training process's start until its policy's periodic
evaluation first reaches hover's total reward, greedy's, and 80% and 90% of the offline upper
bound's (issue 14), for marjam's learners and Stable-Baselines3's SAC.

    python benchmarks/time_to_quality.py run [--scenarios approach,extended] [--subjects all]
                                             [--seeds 0,1,2] [--cap-min 15]
    python benchmarks/time_to_quality.py report      # the tables (Markdown) and the figure

**The clock** starts at the training process's start (each subject and seed runs in a process of
its own, one after another): imports, the predictor's fitting (a fresh cache for every run: each
pays it), compilation and evaluations included.  Each record also keeps the evaluations' own
seconds, so the report gives the time without them too.

**Evaluations** during training are marjam's protocol on the validation seeds (10 episodes from
2000, the trainer's ``eval_seed``), every ``eval_every`` env steps of the subject; a threshold is
**reached** at the first evaluation whose mean total reward is at least the threshold's.  The
thresholds: hover's and greedy's mean total reward on those same validation episodes, and (on
approach) 80% and 90% of the mean, over the evaluation protocol's 10 test episodes (seeds 1000-1009), of each
episode's offline upper bound (`marjam.analysis.upper_bound`, warm-started from the heuristic
planner's episode, the best planner's).  A run stops at its cap, or once it has reached its
scenario's highest threshold.  The policy it ends with (marjam: its best validation evaluation,
`TrainConfig.final_policy`; SB3: its last) is then evaluated on the test seeds: **held** means at
least 95% of greedy's mean there.

**Records** (compact, committed): ``benchmarks/records/time_to_quality/thresholds-SCENARIO.json``
and one ``SCENARIO-SUBJECT-seedS.json`` per finished run.  `run` skips the runs it has records
of, so a benchmark stopped part-way resumes where it stopped on any machine.
"""

import argparse
import dataclasses
import datetime
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RECORDS = Path(os.environ.get("MARJAM_TTQ_RECORDS") or Path(__file__).resolve().parent / "records" / "time_to_quality")
"""Where the records are: the committed folder (``MARJAM_TTQ_RECORDS`` names another, for a trial)."""
FIGURE = Path(__file__).resolve().parent / "time_to_quality.png"
VALIDATION_SEED, TEST_SEED, EPISODES = 2000, 1000, 10
HELD = 0.95
"""A run holds its level when its final policy's test mean is at least this share of greedy's."""
BOUND_SHARES = (0.8, 0.9)


@dataclasses.dataclass(frozen=True)
class Subject:
    name: str
    label: str
    library: str
    """'marjam', 'sb3' or 'sbx'."""
    algo: str = "sac"
    preset: str | None = None
    eval_every: int = 1000
    """Env steps between evaluations: fine enough to resolve the time, a small share of it."""
    train: dict = dataclasses.field(default_factory=dict)
    """`TrainConfig` fields over the preset's (a candidate pace)."""
    algorithm: dict = dataclasses.field(default_factory=dict)
    """The algorithm's config fields over the preset's."""


SUBJECTS = {s.name: s for s in (  # in the order a seed runs them: the comparisons first
    Subject("sac-cvae", "marjam SAC-CVAE (defaults)", "marjam", "sac-cvae"),
    Subject("sb3-sac", "SB3 SAC on JointGymEnv (its defaults)", "sb3"),
    Subject("sac-cvae-paper", "marjam SAC-CVAE (paper preset)", "marjam", "sac-cvae", "paper"),
    Subject("sbx-sac", "SBX SAC on JointGymEnv (its defaults)", "sbx"),
    Subject("sac", "marjam SAC (defaults)", "marjam", "sac"),
    Subject("td3", "marjam TD3 (defaults)", "marjam", "td3"),
    Subject("ppo", "marjam PPO (defaults)", "marjam", "ppo", eval_every=8192),
    # the candidate per-scenario pace on extended (benchmarks/README.md, "What bounds SAC-CVAE on
    # `extended`"): the defaults' 32 copies at the paper preset's one update of batch 128 per env step
    Subject("sac-cvae-b128", "marjam SAC-CVAE (32 copies, one update of batch 128 per env step)", "marjam",
            "sac-cvae", train={"updates_per_step": 1.0}, algorithm={"batch_size": 128}),
)}


# --- thresholds -------------------------------------------------------------------


def thresholds(scenario, bound_iterations=None):
    """{name: mean total reward} of hover and greedy on the validation and the test episodes and,
    on approach, the offline bound's mean over the test episodes; computed once, then read back."""
    from marjam.files import read_json, write_json

    path = RECORDS / f"thresholds-{scenario}.json"
    if path.is_file():
        return read_json(path, "thresholds")
    from marjam.analysis.upper_bound import DEFAULT_MAX_ITERATIONS, upper_bound
    from marjam.episodes import EpisodeRecorder
    from marjam.evaluation import evaluate
    from marjam.policies import make_policy

    out = {"scenario": scenario}
    for name in ("hover", "greedy"):
        policy, run_on = make_policy(name, scenario, seed=0)
        for split, seed in (("validation", VALIDATION_SEED), ("test", TEST_SEED)):
            result = evaluate(run_on, policy, EPISODES, seed, progress=False)
            out[f"{name}_{split}"] = result["metrics"]["total_reward"]["mean"]
    if scenario == "approach":
        policy, run_on = make_policy("heuristic", scenario, seed=0)
        recorder = EpisodeRecorder()
        evaluate(run_on, policy, EPISODES, TEST_SEED, progress=False, recorder=recorder)
        bounds = []
        for episode in recorder.episodes:
            bound = upper_bound(run_on, episode, bound_iterations or DEFAULT_MAX_ITERATIONS)
            bounds.append(bound.total_reward)
            print(f"  upper bound of test episode {episode.seed}: {bound.total_reward:.1f} "
                  f"({bound.wall_s:.0f} s)", file=sys.stderr)
        out["upper_bound_test"] = float(np.mean(bounds))
        out["upper_bound_per_episode"] = bounds
    RECORDS.mkdir(parents=True, exist_ok=True)
    write_json(path, out)
    return out


def levels(limits):
    """[(label, total reward)] of the thresholds of a scenario, lowest first."""
    out = [("hover", limits["hover_validation"]), ("greedy", limits["greedy_validation"])]
    if "upper_bound_test" in limits:
        out += [(f"{share:.0%} of bound", share * limits["upper_bound_test"]) for share in BOUND_SHARES]
    return sorted(out, key=lambda level: level[1])


# --- one run (in its own process) ---------------------------------------------------------


def _process_start():
    import psutil

    return psutil.Process().create_time()


class _Curve:
    """The evaluations of one run, on the clock from its process's start."""

    def __init__(self, started, cap_s, top):
        self.started, self.cap_s, self.top = started, cap_s, top
        self.points, self.reason = [], "cap"

    def add(self, env_steps, eval_s, reward):
        self.points.append({"env_steps": int(env_steps), "wall_s": round(time.time() - self.started, 2),
                            "eval_s": round(eval_s, 2), "total_reward": float(reward)})
        if reward >= self.top:
            self.reason = "reached"

    def done(self):
        return self.reason == "reached" or time.time() - self.started >= self.cap_s


def marjam_settings(subject, seed, scenario):
    """(TrainConfig, the algorithm's config) of a marjam subject on `scenario` (a name or a
    `Scenario`, whose budget may move the default discount): the defaults, then its preset, then its
    own fields."""
    from marjam.learning.algorithms import algo_config_for
    from marjam.scenario import load_scenario
    from marjam.runs.settings import preset
    from marjam.learning.trainer import TrainConfig

    chosen = preset(subject.preset)
    config = TrainConfig(**{**chosen.train, **subject.train, "algo": subject.algo, "steps": 10 ** 9, "seed": seed,
                            "eval_every": subject.eval_every})
    return config, algo_config_for(subject.algo, {**chosen.algorithm.get(subject.algo, {}), **subject.algorithm},
                                   scenario=load_scenario(scenario))


def _run_marjam(subject, scenario, seed, curve, folder):
    from marjam.learning.callbacks import Callback
    from marjam.learning.trainer import Trainer

    config, algo_config = marjam_settings(subject, seed, scenario)

    class Watch(Callback):
        """Adds each evaluation to the curve; ends the run once it is done (reached, or out of time)."""

        def on_step(self, step):
            return not curve.done()

        def on_evaluation(self, line):
            curve.add(line["env_steps"], line["eval_s"], line["eval"]["total_reward"]["mean"])
            return not curve.done()

    trainer = Trainer(scenario, config, algo_config=algo_config, out=folder / "run", progress=False)
    final = trainer.train(callbacks=[Watch()])
    return final["metrics"]["total_reward"]["mean"], final["policy_env_steps"]


def _run_sb3_family(subject, scenario, seed, curve):
    import torch

    from marjam.evaluation import evaluate
    from marjam.wrappers import JointActionPolicy, JointGymEnv

    if subject.library == "sbx":
        from sbx import SAC
    else:
        from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)  # as marjam's runs: one thread (the networks are small)
    model = SAC("MlpPolicy", JointGymEnv(scenario), seed=seed, verbose=0)

    def policy():
        return JointActionPolicy(lambda states: model.predict(states, deterministic=True)[0], subject.name)

    class Watch(BaseCallback):
        eval_s = 0.0

        def _on_step(self):
            if self.num_timesteps % subject.eval_every:
                return True
            begun = time.perf_counter()
            result = evaluate(scenario, policy(), EPISODES, VALIDATION_SEED, progress=False)
            self.eval_s += time.perf_counter() - begun
            curve.add(self.num_timesteps, self.eval_s, result["metrics"]["total_reward"]["mean"])
            return not curve.done()

    watch = Watch()
    model.learn(total_timesteps=10 ** 9, callback=watch)
    final = evaluate(scenario, policy(), EPISODES, TEST_SEED, progress=False)
    return final["metrics"]["total_reward"]["mean"], int(model.num_timesteps)


def one(subject_name, scenario, seed, cap_s):
    """Train one subject on one seed (this process), and write its record."""
    from marjam.files import write_json

    started = _process_start()
    subject = SUBJECTS[subject_name]
    limits = thresholds(scenario)
    curve = _Curve(started, cap_s, levels(limits)[-1][1])
    with tempfile.TemporaryDirectory() as folder:  # a fresh predictor cache: this run pays the fitting
        if subject.library == "marjam":
            final, policy_steps = _run_marjam(subject, scenario, seed, curve, Path(folder))
        else:
            final, policy_steps = _run_sb3_family(subject, scenario, seed, curve)
    write_json(record_path(scenario, subject_name, seed), {
        "subject": subject_name, "label": subject.label, "scenario": scenario, "seed": seed, "cap_s": cap_s,
        "stopped": curve.reason, "curve": curve.points, "final_test_reward": final,
        "final_policy_env_steps": policy_steps, "total_s": round(time.time() - started, 2), **machine()})


def record_path(scenario, subject, seed):
    return RECORDS / f"{scenario}-{subject}-seed{seed}.json"


def machine():
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip()
    return {"date": f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC", "commit": commit,
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"}


def available(subject):
    if subject.library == "marjam":
        return True
    try:
        __import__("sbx" if subject.library == "sbx" else "stable_baselines3")
    except ImportError:
        return False
    return True


def run(args):
    """Every missing record, a seed of every subject before the next seed of any (so a benchmark
    stopped part-way has the subjects side by side)."""
    subjects = [name for name in (list(SUBJECTS) if args.subjects == "all" else args.subjects.split(","))
                if available(SUBJECTS[name]) or print(f"{name}: not installed, skipped", file=sys.stderr)]
    for scenario in args.scenarios.split(","):
        print(f"thresholds on {scenario}: {thresholds(scenario)}", file=sys.stderr)
        for seed in map(int, args.seeds.split(",")):
            for name in subjects:
                if record_path(scenario, name, seed).is_file():
                    continue
                print(f"{scenario} {name} seed {seed} ...", file=sys.stderr, flush=True)
                subprocess.run([sys.executable, __file__, "one", name, scenario, str(seed), str(args.cap_min * 60)],
                               check=True, env={**os.environ, "MARJAM_TTQ_RECORDS": str(RECORDS)})


# --- the report --------------------------------------------------------------------


def _records():
    from marjam.files import read_json

    return [read_json(path, "time-to-quality record") for path in sorted(RECORDS.glob("*-seed*.json"))]


def _first_at(record, level):
    """The record's first evaluation at `level` or above; None if never."""
    return next((point for point in record["curve"] if point["total_reward"] >= level), None)


def first_reach(record, level, evaluations=True):
    """Seconds until the record's first evaluation at `level` or above (without the evaluations'
    own time if not `evaluations`); None if never."""
    point = _first_at(record, level)
    return None if point is None else point["wall_s"] - (0.0 if evaluations else point["eval_s"])


def steps_at(record, level):
    """Env steps at the record's first evaluation at `level` or above; None if never."""
    point = _first_at(record, level)
    return None if point is None else point["env_steps"]


def steps_per_s(record):
    """Env steps per second of wall-clock over the run, start-up and evaluations included: it shows
    how fast the machine ran this seed, so that minutes on different seeds can be compared."""
    last = record["curve"][-1]
    return last["env_steps"] / last["wall_s"]


def _cell(times, cap_s):
    reached = sorted(t for t in times if t is not None)
    if len(reached) * 2 <= len(times):  # the median seed did not reach it
        return f"not reached ({len(reached)}/{len(times)})"
    ordered = sorted(times, key=lambda t: float("inf") if t is None else t)
    median = ordered[len(ordered) // 2] if len(ordered) % 2 else 0.5 * (ordered[len(ordered) // 2 - 1] +
                                                                        ordered[len(ordered) // 2])
    high = f">{cap_s / 60:.0f}" if len(reached) < len(times) else f"{reached[-1] / 60:.1f}"
    return f"{median / 60:.1f} ({reached[0] / 60:.1f} to {high})"


def report(args):
    records = _records()
    by = {}
    for r in records:
        by.setdefault(r["scenario"], {}).setdefault(r["subject"], []).append(r)
    from marjam.files import read_json

    for scenario, subjects in by.items():
        subjects = {name: subjects[name] for name in SUBJECTS if name in subjects}  # the subjects' order
        by[scenario] = subjects
        limits = read_json(RECORDS / f"thresholds-{scenario}.json", "thresholds")
        marks = levels(limits)
        print(f"\n**{scenario}**: thresholds " + ", ".join(f"{name} {value:.1f}" for name, value in marks)
              + f" (validation seeds; greedy's test mean {limits['greedy_test']:.1f})\n")
        head = ["subject", "seeds"] + [f"{name}, min" for name, _ in marks] + ["held", "final test reward"]
        print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
        for name, runs in subjects.items():
            cap = runs[0]["cap_s"]
            cells = []
            for _, value in marks:
                with_eval = _cell([first_reach(r, value) for r in runs], cap)
                without = _cell([first_reach(r, value, evaluations=False) for r in runs], cap)
                cells.append(with_eval if with_eval == without else f"{with_eval}; {without} w/o eval")
            held = sum(r["final_test_reward"] >= HELD * limits["greedy_test"] for r in runs)
            finals = ", ".join(f"{r['final_test_reward']:.1f}" for r in sorted(runs, key=lambda r: r["seed"]))
            print(f"| {runs[0]['label']} | {len(runs)} | " + " | ".join(cells) + f" | {held}/{len(runs)} | {finals} |")
        _by_seed(subjects, marks)
    figure(by)


def _steps_cell(steps):
    return "not reached" if steps is None else f"{steps:,}"


def _by_seed(subjects, marks):
    """Per seed: the env steps at greedy's level (independent of the machine's speed) and the env
    steps per second over the run (each seed's subjects ran side by side, one machine; seeds may
    have run on different machines)."""
    greedy = dict(marks)["greedy"]
    seeds = sorted({r["seed"] for runs in subjects.values() for r in runs})
    print("\n| subject | " + " | ".join(f"seed {s}: greedy at, env steps" for s in seeds) + " | "
          + " | ".join(f"seed {s}: env steps/s" for s in seeds) + " |\n|" + "---|" * (1 + 2 * len(seeds)))
    for runs in subjects.values():
        of = {r["seed"]: r for r in runs}
        reach = [_steps_cell(steps_at(of[s], greedy)) if s in of else "" for s in seeds]
        speed = [f"{steps_per_s(of[s]):.0f}" if s in of else "" for s in seeds]
        print(f"| {runs[0]['label']} | " + " | ".join(reach + speed) + " |")


def figure(by):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marjam.files import read_json, write_figure

    fig, axes = plt.subplots(1, len(by), figsize=(6.5 * len(by), 5.5), squeeze=False)
    colours = dict(zip(SUBJECTS, plt.get_cmap("tab10").colors))
    for ax, (scenario, subjects) in zip(axes[0], by.items()):
        for name, runs in subjects.items():
            for i, r in enumerate(runs):
                ax.plot([p["wall_s"] / 60 for p in r["curve"]], [p["total_reward"] for p in r["curve"]],
                        color=colours[name], lw=1.0, alpha=0.8, label=r["label"] if i == 0 else None)
        limits = read_json(RECORDS / f"thresholds-{scenario}.json", "thresholds")
        for label, value in levels(limits):
            ax.axhline(value, color="0.4", ls="--", lw=0.8)
            ax.annotate(label, (0.99, value), xycoords=("axes fraction", "data"), ha="right", va="bottom",
                        fontsize=8, color="0.3")
        ax.set(title=f"{scenario}: evaluation (validation seeds) against wall-clock", xlabel="wall-clock (min)",
               ylabel="mean total reward (no unit)")
    legend = {}  # one legend for both panels, every subject once: two side by side ran into each other
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.legend(legend.values(), legend.keys(), fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=3,
               frameon=False)
    write_figure(fig, FIGURE, bbox_inches="tight")  # the legend sits under the axes
    print(f"\nfigure: {FIGURE}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("run")
    p.add_argument("--scenarios", default="approach,extended")
    p.add_argument("--subjects", default="all")
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--cap-min", type=float, default=15.0)
    p.set_defaults(func=run)
    p = commands.add_parser("report")
    p.set_defaults(func=report)
    p = commands.add_parser("one")
    p.add_argument("subject", choices=sorted(SUBJECTS))
    p.add_argument("scenario")
    p.add_argument("seed", type=int)
    p.add_argument("cap_s", type=float)
    p.set_defaults(func=lambda a: one(a.subject, a.scenario, a.seed, a.cap_s))
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
