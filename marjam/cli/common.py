"""What several commands share: the flag parsers, the scenario changes (--weights, --no-jamming),
the episode outputs (--rerun, --save-episodes) and the exit codes."""

import argparse
import errno
import json
import math
import operator
import socket
import sys

from ..errors import InvalidInput
from ..evaluation import evaluate
from ..files import check_output_dir, check_output_file
from ..scenario import load_scenario
from ..validation import shown

EXIT_OK, EXIT_FAILURE, EXIT_INVALID = 0, 1, 2


class InvalidFlags(InvalidInput):
    """A bad combination of flags or a missing path: exit status 2, one paragraph."""


_BOUNDS = {"ge": (operator.ge, "at least"), "gt": (operator.gt, "more than"), "le": (operator.le, "at most"),
           "lt": (operator.lt, "less than")}


def bounded(kind, **bounds):
    """An argparse type: text read as `kind` (int or float), finite, within `bounds` (``ge``, ``gt``,
    ``le``, ``lt``: a setting's checks, `marjam.validation.setting`)."""
    noun = "an integer" if kind is int else "a number"

    def parse(text):
        try:
            value = kind(text)
        except ValueError:  # not a number, or an integer of over 4,300 digits
            raise argparse.ArgumentTypeError(f"expected {noun}, got {shown(text)}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {shown(text)}")
        for name, bound in bounds.items():
            holds, words = _BOUNDS[name]
            if not holds(value, bound):
                got = f"{value:g}" if isinstance(value, float) or abs(value) < 10 ** 15 else shown(text)
                raise argparse.ArgumentTypeError(f"must be {words} {bound:g}, got {got}")
        return value

    parse.__name__ = noun.split()[-1]
    return parse


def int_at_least(lowest):
    return bounded(int, ge=lowest)


def discount(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"a discount must lie in (0, 1), got {value:g}")
    return value


def weights_pair(text):
    """'W1,W2': the reward weights w_secrecy, w_energy (docs/MODEL.md, "Reward and penalties")."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected W1,W2 (two numbers), got {text!r}") from None


def add_scenario_changes(p):
    p.add_argument("--weights", type=weights_pair, metavar="W1,W2",
                   help="reward weights w_secrecy,w_energy, overriding the scenario's (e.g. 0.6,0.4)")
    p.add_argument("--no-jamming", action="store_true",
                   help="the non-jamming baseline: the jammers are absent (they neither fly nor transmit, and "
                        "their energy is not counted); Alice alone is controlled")


def add_candidates(p):
    p.add_argument("--candidates", type=int_at_least(1), default=64, metavar="C",
                   help="greedy: candidate joint actions tried on clones of the state each slot (default 64)")


def policy_options(args):
    return {"candidates": args.candidates} if args.policy == "greedy" else {}


def add_rerun(p):
    p.add_argument("--rerun", nargs="+", metavar=("SINK", "TARGET"),
                   help="log the episodes to rerun: 'spawn' (a local viewer, live), 'save FILE.rrd', 'serve' "
                        "(gRPC plus the web viewer on this machine; prints the URL; Ctrl-C stops) or "
                        "'connect [URL]' (a running viewer)")


def add_episode_output(p):
    add_rerun(p)
    p.add_argument("--save-episodes", metavar="DIR",
                   help="store every episode (positions, estimates, powers, metrics) as DIR/episode_<seed>.npz, "
                        "for `marjam replay`")


def rerun_sink(args):
    """(sink, target) of --rerun, checked; (None, None) without it.  The target of 'serve' is its
    (gRPC port, web viewer port), either None where not given."""
    if not args.rerun:
        return None, None
    from ..viz.rerun import SINKS

    forms = "spawn, save FILE.rrd, serve [GRPC_PORT [WEB_PORT]] or connect [URL]"
    sink, *rest = args.rerun
    if sink not in SINKS or len(rest) > (2 if sink == "serve" else 1):
        raise InvalidFlags(f"--rerun takes {forms}, got {' '.join(args.rerun)}")
    if sink == "save" and not rest:
        raise InvalidFlags("--rerun save needs a FILE.rrd to write")
    if sink == "spawn" and rest:
        raise InvalidFlags(f"--rerun spawn takes no argument, got {rest[0]!r}")
    if sink == "serve":
        if not all(port.isascii() and port.isdigit() and len(port) <= 5 and 0 < int(port) < 65536 for port in rest):
            raise InvalidFlags(f"--rerun serve takes up to two TCP ports (1-65535), gRPC then web viewer, "
                                f"got {shown(' '.join(rest))}")
        for port, role in zip(rest, ("gRPC", "web viewer")):
            _port_free(int(port), role)
        ports = [int(port) for port in rest] + [None] * (2 - len(rest))
        return sink, (tuple(ports) if rest else None)
    if sink == "connect" and rest and not rest[0].startswith(RERUN_URL_SCHEMES):
        raise InvalidFlags(f"--rerun connect: {shown(rest[0])} is not a rerun viewer's URL: it starts with "
                           f"{', '.join(RERUN_URL_SCHEMES)} (rerun's default is rerun+http://127.0.0.1:9876/proxy)")
    return sink, (rest[0] if rest else None)


RERUN_URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
"""The schemes a rerun gRPC URL starts with (what rerun's connect_grpc accepts)."""


def _port_free(port, role):
    """Refuse (`InvalidFlags`), before any work, a --rerun serve port something already listens on."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as a server binds: TIME_WAIT is no owner
        try:
            probe.bind(("", port))
        except OSError as exc:
            why = ("in use (another program, or another marjam, serves on it)" if exc.errno == errno.EADDRINUSE
                   else f"not available here ({exc.strerror or exc})")
            raise InvalidFlags(f"--rerun serve: the {role} port {port} is {why}: give another port, or none "
                               "(then a free one is chosen)") from None


class EpisodeOutput:
    """What --rerun and --save-episodes ask of an evaluation or a replay."""

    def __init__(self, args):
        self.sink, self.target = rerun_sink(args)
        self.directory = getattr(args, "save_episodes", None)
        if self.directory is not None:
            check_output_dir(self.directory, "--save-episodes")
        if self.sink == "save":
            check_output_file(self.target, "--rerun save")
        self.recording = self.logger = None
        if self.sink is not None:
            from ..viz.rerun import open_logger

            self.recording, self.sink, self.logger = open_logger(self.sink, self.target)

    def recorder(self):
        """An `EpisodeRecorder` logging live, or None when nothing is asked for."""
        if self.logger is None and self.directory is None:
            return None
        from ..episodes import EpisodeRecorder

        return EpisodeRecorder([self.logger.log_row] if self.logger is not None else [])

    def finish(self, episodes):
        """Store `episodes` where --save-episodes asks, end the rerun recording, and say where each went."""
        if self.directory is not None:
            from ..episodes import save_episode

            for episode in episodes:
                save_episode(episode, self.directory)
            print(f"marjam: saved {len(episodes)} episode(s) to {self.directory}/episode_<seed>.npz "
                  f"(`marjam replay {self.directory}` replays them)", file=sys.stderr)
        if self.recording is not None:
            from ..viz.rerun import flush, wait_while_served

            flush(self.recording, self.sink, self.target)
            seeds = ", ".join(str(episode.seed) for episode in episodes)
            what = (f"{len(episodes)} episodes (seeds {seeds}), a tab each" if len(episodes) > 1 else
                    f"1 episode (seed {seeds})")
            if self.sink == "save":
                print(f"marjam: wrote the rerun recording of {what} to {self.target} (open it with "
                      f"`rerun {self.target}`)", file=sys.stderr)
            elif self.sink == "spawn":
                print(f"marjam: streamed {what} to the rerun viewer spawned here", file=sys.stderr)
            elif self.sink == "connect":
                print(f"marjam: streamed {what} to the rerun viewer at "
                      f"{self.target or 'its default address, 127.0.0.1:9876'}", file=sys.stderr)
            wait_while_served(self.sink)
            self.recording.disconnect()


def evaluate_and_print(scenario, policy, args):
    """Evaluate with --rerun and --save-episodes honoured, then print the results: one JSON object
    with --json, else the table."""
    from ..evaluation import format_results

    results = evaluate_with_output(scenario, policy, args)
    print(json.dumps(results, allow_nan=False) if args.json else format_results(results))
    return EXIT_OK


def evaluate_with_output(scenario, policy, args):
    output = EpisodeOutput(args)
    recorder = output.recorder()
    results = evaluate(scenario, policy, episodes=args.episodes, seed=args.seed, progress=True, recorder=recorder)
    if recorder is not None:
        output.finish(recorder.episodes)
    return results


def changed_scenario(spec, args):
    """The scenario named or loaded, with --weights and --no-jamming applied."""
    return load_scenario(spec).changed(args.weights, jamming=not args.no_jamming)


