"""`marjam replay FILE_OR_DIR`: log stored episodes to rerun, or draw one (--png, --video)."""

import sys
from pathlib import Path

from ..files import check_output_file
from .common import EXIT_OK, EpisodeOutput, InvalidFlags, add_rerun, bounded, int_at_least, rerun_sink

MAX_FPS = 120
"""--fps's upper bound: more frames a second than a screen shows would only make the file larger."""


def seed_list(seeds):
    """Seeds as a short list: runs of consecutive ones as ranges ("1000-1009, 2000")."""
    ranges = []
    for seed in seeds:
        if ranges and seed == ranges[-1][1] + 1:
            ranges[-1][1] = seed
        else:
            ranges.append([seed, seed])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in ranges)


def _replay_input(path):
    """Refuse, before numpy would, a file that is not an episode archive: a rerun recording (what
    --rerun save writes, and easily mistaken for one) gets the command that opens it."""
    path = Path(path)
    if not path.is_file() or path.suffix == ".npz":
        return
    reads = "replay reads the .npz episodes that --save-episodes writes (a file or a folder of them)"
    if path.suffix in (".rrd", ".rbl"):
        raise InvalidFlags(f"{reads}; {path} is a rerun recording: open it with `rerun {path}`")
    raise InvalidFlags(f"{reads}; {path} is not one (no .npz suffix)")


def _replay(args):
    from ..episodes import load_episodes

    _replay_input(args.path)
    if args.png:
        check_output_file(args.png, "--png")
    if args.video:
        from ..viz.video import check_video_file

        check_output_file(args.video, "--video")
        check_video_file(args.video, "--video")  # a suffix it writes, and for .mp4 the video extra
    if args.rerun:
        rerun_sink(args)  # a bad sink is refused before the episodes are read
        if args.rerun[0] == "save" and len(args.rerun) > 1:
            check_output_file(args.rerun[1], "--rerun save")
    try:
        episodes = load_episodes(args.path)
    except (FileNotFoundError, ValueError) as exc:
        raise InvalidFlags(str(exc)) from None
    if args.seed is not None:
        stored = sorted(e.seed for e in episodes)
        episodes = [e for e in episodes if e.seed == args.seed]
        if not episodes:
            raise InvalidFlags(f"{args.path}: no episode with seed {args.seed}; the seeds stored: {seed_list(stored)}")
    if not args.rerun and not args.png and not args.video:
        raise InvalidFlags("replay needs --rerun SINK (a viewer or a file), --png FILE and/or --video FILE")
    if args.png:
        from ..viz.figure import DPI, FIGURE_SIZE_IN, episode_figure

        episode_figure(episodes[0], args.png)
        width, height = (round(DPI * inches) for inches in FIGURE_SIZE_IN)
        others = f"; the first of {len(episodes)}, --seed S draws another" if len(episodes) > 1 else ""
        print(f"marjam: wrote the figure of episode seed {episodes[0].seed} to {args.png} "
              f"({width} x {height} pixels{others})", file=sys.stderr)
    if args.video:
        from ..viz.video import episode_video

        episode_video(episodes[0], args.video, fps=args.fps)
        others = f"; the first of {len(episodes)}, --seed S animates another" if len(episodes) > 1 else ""
        print(f"marjam: wrote the animation of episode seed {episodes[0].seed} to {args.video} "
              f"({episodes[0].slots} frames, one per slot, at {args.fps} a second{others})", file=sys.stderr)
    if args.rerun:
        output = EpisodeOutput(args)
        for index, episode in enumerate(episodes):
            output.logger.log_episode(episode, index)
        output.finish(episodes)  # replay has no --save-episodes: this only ends the recording and says where
    return EXIT_OK


def add_replay(subparsers):
    p = subparsers.add_parser(
        "replay", help="log stored episodes to rerun, or draw one as a PNG or an animation",
        description="Log episodes stored by `marjam eval --save-episodes DIR` (or `marjam run`) to rerun without "
                    "recomputing them, each in its own tab (entities under episode_<seed>/), and/or draw the "
                    "first as a static figure (3D trajectories beside the secrecy rate per slot) or animate "
                    "that figure slot by slot.")
    p.add_argument("path", metavar="FILE_OR_DIR",
                   help="an episode_<seed>.npz file, or a folder of them (not an .rrd: open that with `rerun FILE`)")
    p.add_argument("--seed", type=int_at_least(0), metavar="S", help="only the episode of seed S")
    p.add_argument("--png", metavar="FILE", help="draw the (first) episode to FILE (1200 x 500 pixels)")
    p.add_argument("--video", metavar="FILE",
                   help="animate the (first) episode to FILE.mp4 (needs pip install 'marjam[video]') or FILE.gif: "
                        "the --png figure after each slot, one frame per slot (1200 x 500 pixels)")
    p.add_argument("--fps", type=bounded(int, ge=1, le=MAX_FPS), default=10, metavar="F",  # episode_video.FPS
                   help=f"--video: frames, that is slots, a second, 1 to {MAX_FPS} (default 10: a 100-slot "
                        "episode lasts 10 s)")
    add_rerun(p)
    p.set_defaults(func=_replay)


