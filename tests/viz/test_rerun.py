"""rerun logging, stored episodes, replay and the static figure."""

import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from rerun.chunk import RrdReader

import marjam
from marjam.cli import main
from marjam.episodes import HELD, OBSERVED, EpisodeRecorder, load_episodes, save_episode
from marjam.evaluation import evaluate
from marjam.policies import make_policy
from marjam.viz.rerun import EpisodeLogger, open_recording


def read_recording(path):
    """{entity path: {slot: {column: value}}} of every time-indexed row of an .rrd file, after
    checking that no entity holds two rows at one slot (two episodes on one entity would)."""
    rows = {}
    for chunk in RrdReader(path).store().stream():
        if str(chunk.entity_path).startswith("/__"):  # rerun's own, e.g. the recording's properties
            continue
        entity = rows.setdefault(str(chunk.entity_path), {})
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n]
        columns = {n: batch.column(n).to_pylist() for n in names}
        for i, slot in enumerate(batch.column("slot").to_pylist()):
            assert slot not in entity, f"{chunk.entity_path} has two rows at slot {slot}"
            entity[slot] = {n: columns[n][i] for n in names if columns[n][i] is not None}
    return rows


def read_static(path):
    """{entity path: {column: value}} of the static rows of an .rrd file (styles, boxes, the sea)."""
    rows = {}
    for chunk in RrdReader(path).store().stream():
        if chunk.is_static:
            batch = chunk.to_record_batch()
            rows.setdefault(str(chunk.entity_path), {}).update(
                {n: batch.column(n).to_pylist()[-1] for n in batch.schema.names if ":" in n})
    return rows


def view_origins(path):
    """The origin of every view the blueprints in an .rrd file lay out."""
    reader = RrdReader(path)
    origins = set()
    for store in reader.blueprints():
        for chunk in reader.store(store=store).stream():
            batch = chunk.to_record_batch()
            if "ViewBlueprint:space_origin" in batch.schema.names:
                origins.update(o[0] for o in batch.column("ViewBlueprint:space_origin").to_pylist() if o)
    return origins


def record_live(tmp_path, scenario="approach", policy="random", episodes=1, seed=1000):
    """Evaluate with a live logger into tmp_path/live.rrd; returns the recorded episodes."""
    recording, _ = open_recording("save", str(tmp_path / "live.rrd"))
    recorder = EpisodeRecorder([EpisodeLogger(recording).log_row])
    chosen, run_on = make_policy(policy, scenario, seed=0)
    evaluate(run_on, chosen, episodes=episodes, seed=seed, progress=False, recorder=recorder)
    recording.disconnect()
    return recorder.episodes


def test_a_saved_recording_holds_every_slot_and_the_positions_the_environment_reports(tmp_path):
    episode, = record_live(tmp_path)
    rows = read_recording(tmp_path / "live.rrd")
    root = "/episode_1000"  # the episode's subtree, named by its seed
    for path in ("world/alice", "world/bob_0", "world/eve_0", "world/eve_0/estimate", "world/vessel",
                 "world/vessel/track", "world/sea", "world/boxes/alice", "world/links/data", "world/links/bob_0",
                 "plots/secrecy/total", "plots/rate/mu", "plots/rate/eve_0", "plots/power/bob_0",
                 "plots/budget/alice", "plots/energy/total", "plots/reward/reward"):
        assert f"{root}/{path}" in rows, path
    assert sorted(rows[f"{root}/world/alice"]) == list(range(101))  # the reset and 100 slots
    assert len(rows[f"{root}/plots/secrecy/total"]) == 100
    # the same episode in a plain PettingZoo loop, acting as the recording's policy did
    env = marjam.parallel_env("approach")
    env.reset(seed=1000)
    policy, _ = make_policy("random", "approach", seed=0)
    for slot in range(1, 38):
        actions = policy.act(env.simulator.obs_alice, env.simulator.obs_bobs, env.simulator.state)[0]
        infos = env.step(dict(zip(env.possible_agents, actions)))[4]
    logged = rows[f"{root}/world/bob_0"][37]["Points3D:positions"][0]
    np.testing.assert_allclose(logged, infos["alice"]["positions"]["bob_0"], rtol=1e-6)
    assert rows[f"{root}/plots/secrecy/total"][37]["Scalars:scalars"][0] == pytest.approx(
        infos["alice"]["secrecy_rate"], rel=1e-9)
    np.testing.assert_allclose(episode.uav_pos[37, 1], infos["alice"]["positions"]["bob_0"])


def test_several_episodes_each_have_their_own_entities_views_and_tab(tmp_path):
    record_live(tmp_path, episodes=3)
    rows = read_recording(tmp_path / "live.rrd")  # also: no entity has two rows at one slot
    roots = {path.split("/")[1] for path in rows}
    assert roots == {"episode_1000", "episode_1001", "episode_1002"}
    for seed in (1000, 1001, 1002):
        assert sorted(rows[f"/episode_{seed}/world/alice"]) == list(range(101))
        assert sorted(rows[f"/episode_{seed}/plots/secrecy/total"]) == list(range(1, 101))
    positions = {seed: rows[f"/episode_{seed}/world/alice"][50]["Points3D:positions"][0] for seed in (1000, 1001)}
    assert positions[1000] != positions[1001]  # each subtree holds its own episode, not a mixture
    # every view shows one episode's subtree: its scene, or one of its plots
    origins = view_origins(tmp_path / "live.rrd")
    for seed in (1000, 1001, 1002):
        assert f"episode_{seed}/world" in origins
        assert {f"episode_{seed}/plots/{plot}" for plot in ("secrecy", "rate", "power", "budget", "energy",
                                                            "reward")} <= origins
    assert all(origin.startswith("episode_") for origin in origins)


def test_two_episodes_of_one_seed_in_one_recording_get_two_subtrees(tmp_path):
    recording, _ = open_recording("save", str(tmp_path / "twice.rrd"))
    logger = EpisodeLogger(recording)
    first, = record_live(tmp_path)
    again = EpisodeRecorder()
    chosen, run_on = make_policy("hover", "approach", seed=0)
    evaluate(run_on, chosen, episodes=1, seed=1000, progress=False, recorder=again)
    logger.log_episode(first, 0)
    logger.log_episode(again.episodes[0], 1)
    recording.disconnect()
    roots = {path.split("/")[1] for path in read_recording(tmp_path / "twice.rrd")}
    assert roots == {"episode_1000", "episode_1000_2"}


def test_a_replayed_episode_gives_the_recording_that_logging_it_live_gave(tmp_path, capsys):
    episodes = record_live(tmp_path, episodes=2)
    for episode in episodes:
        save_episode(episode, tmp_path / "episodes")
    assert main(["replay", str(tmp_path / "episodes"), "--rerun", "save", str(tmp_path / "replay.rrd")]) == 0
    assert f"wrote the rerun recording of 2 episodes (seeds 1000, 1001), a tab each to {tmp_path / 'replay.rrd'}" \
        in capsys.readouterr().err
    live, replay = read_recording(tmp_path / "live.rrd"), read_recording(tmp_path / "replay.rrd")
    assert live.keys() == replay.keys()
    for seed in (1000, 1001):
        for name in ("world/alice", "world/eve_0", "world/eve_0/estimate", "world/vessel"):
            path = f"/episode_{seed}/{name}"
            assert live[path].keys() == replay[path].keys()
            for slot, row in live[path].items():
                for column in ("Points3D:positions", "Boxes3D:centers", "Boxes3D:quaternions"):
                    if column in row:
                        assert row[column] == replay[path][slot][column], (path, slot, column)
    assert view_origins(tmp_path / "live.rrd") == view_origins(tmp_path / "replay.rrd")


def test_stored_episodes_round_trip_and_say_how_each_eve_estimate_was_made(tmp_path):
    episode, = record_live(tmp_path)
    path = save_episode(episode, tmp_path)
    assert path.name == "episode_1000.npz"
    loaded, = load_episodes(path)
    assert (loaded.seed, loaded.policy, loaded.agents, loaded.eves) == (1000, "random", ["alice", "bob_0"], ["eve_0"])
    for name, array in episode.arrays.items():
        np.testing.assert_array_equal(loaded.arrays[name], array, err_msg=name)
    kinds = set(loaded.eve_estimate_kind.ravel().tolist())
    assert OBSERVED in kinds and HELD in kinds  # seen with probability 0.8: some slots hold the last sighting
    seen = loaded.eve_estimate_kind == OBSERVED
    error = np.linalg.norm(loaded.eve_estimate[seen] - loaded.eve_pos[seen], axis=-1)
    assert error.max() < 6.0  # an observation is the true position plus 1 m noise per axis


def test_a_trained_policys_lstm_estimates_are_recorded_as_predicted(tmp_path):
    from marjam.episodes import PREDICTED
    from marjam.learning import TrainConfig, Trainer

    trainer = Trainer("approach", TrainConfig(steps=32, envs=4, learning_starts=32, eval_every=32, eval_episodes=1,
                                              predictor_episodes=4, predictor_epochs=1), progress=False)
    trainer.train()
    recorder = EpisodeRecorder()
    evaluate("approach", trainer.policy(), episodes=1, seed=1000, progress=False, recorder=recorder)
    episode, = recorder.episodes
    kinds = set(episode.eve_estimate_kind.ravel().tolist())
    assert kinds == {OBSERVED, PREDICTED}  # the LSTM always has an estimate; observed slots say so
    assert np.isfinite(episode.eve_estimate).all()


def test_the_extended_scenario_replays_with_every_entity_distinct(tmp_path):
    episode, = record_live(tmp_path, scenario="extended")
    save_episode(episode, tmp_path / "episodes")
    assert main(["replay", str(tmp_path / "episodes"), "--rerun", "save", str(tmp_path / "ext.rrd")]) == 0
    rows = read_recording(tmp_path / "ext.rrd")
    agents = ["alice", "bob_0", "bob_1", "bob_2", "eve_0", "eve_1", "eve_2"]
    first = {a: rows[f"/episode_1000/world/{a}"][0] for a in agents}
    assert [first[a]["Points3D:labels"] for a in agents] == [[a] for a in agents]
    colours = [first[a]["Points3D:colors"][0] for a in agents]
    assert len(set(colours)) == len(agents)
    assert len({tuple(first[a]["Points3D:positions"][0]) for a in agents}) == len(agents)
    assert all(f"/episode_1000/world/links/bob_{j}" in rows for j in range(3))
    assert all(f"/episode_1000/plots/secrecy/eve_{m}" in rows for m in range(3))  # per Eve where there are several


def _rgba(colour):
    """A palette colour as rerun stores it: 0xRRGGBBAA."""
    r, g, b, *a = colour
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 255)


def test_the_plots_and_the_scene_share_one_palette_and_only_agents_carry_drawn_labels(tmp_path):
    from marjam.viz import palette

    episode, = record_live(tmp_path, scenario="extended")
    rows, styles = read_recording(tmp_path / "live.rrd"), read_static(tmp_path / "live.rrd")
    root = "/episode_1000"
    for name in episode.agents + episode.eves:
        assert rows[f"{root}/world/{name}"][10]["Points3D:colors"] == [_rgba(palette.agent_colour(name))]
    for name in episode.agents:
        for plot in ("power", "budget"):
            assert styles[f"{root}/plots/{plot}/{name}"]["SeriesLines:colors"] == [_rgba(palette.agent_colour(name))]
    shades = [palette.agent_colour(name) for name in episode.agents]
    assert min(sum(abs(a - b) for a, b in zip(p, q)) for i, p in enumerate(shades) for q in shades[i + 1:]) >= 60
    assert styles[f"{root}/plots/rate/mu"]["SeriesLines:colors"] == [_rgba(palette.VESSEL)]
    assert rows[f"{root}/world/vessel"][10]["Boxes3D:colors"] == [_rgba(palette.VESSEL)]
    # the estimates' and links' labels are for hovering: drawn, they would sit on the agents' own
    for path in ("world/eve_0/estimate", "world/links/data", "world/links/bob_0"):
        row = next(row for row in rows[f"{root}/{path}"].values() if any(k.endswith(":labels") for k in row))
        assert [v for k, v in row.items() if k.endswith(":show_labels")] == [[False]], path


def test_the_png_is_drawn_at_its_size_and_is_not_blank(tmp_path, capsys):
    import matplotlib.image

    episode, = record_live(tmp_path)
    save_episode(episode, tmp_path / "episodes")
    png = tmp_path / "episode.png"
    assert main(["replay", str(tmp_path / "episodes"), "--png", str(png)]) == 0
    assert f"wrote the figure of episode seed 1000 to {png} (1200 x 500 pixels)" in capsys.readouterr().err
    image = matplotlib.image.imread(png)
    assert image.shape[:2] == (500, 1200)
    assert image[..., :3].std() > 0.05  # lines and text on white, not one flat colour


def test_eval_stores_episodes_that_replay_reads_and_says_where_everything_went(tmp_path, capsys):
    out, rrd = tmp_path / "eps", tmp_path / "out.rrd"
    assert main(["eval", "--policy", "hover", "--scenario", "approach", "--episodes", "2", "--seed", "7",
                 "--save-episodes", str(out), "--rerun", "save", str(rrd)]) == 0
    err = capsys.readouterr().err
    assert f"saved 2 episode(s) to {out}/episode_<seed>.npz" in err
    assert f"wrote the rerun recording of 2 episodes (seeds 7, 8), a tab each to {rrd} (open it with `rerun {rrd}`)" \
        in err
    assert {path.split("/")[1] for path in read_recording(rrd)} == {"episode_7", "episode_8"}
    assert sorted(p.name for p in out.iterdir()) == ["episode_7.npz", "episode_8.npz"]
    assert main(["replay", str(out), "--seed", "8", "--png", str(tmp_path / "e8.png")]) == 0
    assert (tmp_path / "e8.png").is_file()


def test_replay_of_a_recording_or_another_file_says_what_replay_reads(tmp_path, capsys):
    rrd = tmp_path / "out.rrd"
    rrd.write_bytes(b"RRF2 not an episode")
    assert main(["replay", str(rrd), "--png", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "replay reads the .npz episodes that --save-episodes writes (a file or a folder of them)" in err
    assert f"{rrd} is a rerun recording: open it with `rerun {rrd}`" in err
    for name, content in (("notes.txt", b"hello"), ("episode_1.npz", b"not a zip archive")):
        (tmp_path / name).write_bytes(content)
        assert main(["replay", str(tmp_path / name), "--png", str(tmp_path / "x.png")]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and "pickled" not in err and str(tmp_path / name) in err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("argv", [["replay", "/no/such/dir", "--png", "x.png"], ["replay", "."],
                                  ["run", "approach", "--policy", "hover", "--rerun", "nowhere"],
                                  ["run", "approach", "--policy", "hover", "--rerun", "save"],
                                  ["run", "approach", "--policy", "hover", "--rerun", "spawn", "extra"],
                                  ["run", "approach", "--policy", "hover", "--rerun", "serve", "port"],
                                  ["run", "approach", "--policy", "hover", "--rerun", "serve", "1", "2", "3"]])
def test_bad_rerun_and_replay_input_exits_2(argv, capsys):
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err


def _free_ports(count):
    """`count` distinct TCP ports nothing listens on now (each bound to port 0 while the others are
    held, so that the system hands out different ones)."""
    sockets = [socket.socket() for _ in range(count)]
    try:
        for probe in sockets:
            probe.bind(("", 0))
        return [probe.getsockname()[1] for probe in sockets]
    finally:
        for probe in sockets:
            probe.close()


def _wait_until_accepting(port, timeout_s):
    """Return once a server accepts connections on loopback `port`; fail after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                return
        except OSError as exc:
            if time.monotonic() > deadline:
                raise AssertionError(f"nothing accepts on port {port} after {timeout_s} s: {exc}") from None
            time.sleep(0.1)


def _run_until(process, text, timeout_s):
    """The process's stderr lines up to one containing `text`, the queue the rest arrive on and the
    thread that reads them (it ends when the process closes stderr), read on a thread so that a
    silent process fails the test after `timeout_s` instead of hanging it."""
    lines = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(line) for line in process.stderr], daemon=True)
    reader.start()
    seen, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            seen.append(lines.get(timeout=max(0.0, deadline - time.monotonic())))
        except queue.Empty:
            break
        if text in seen[-1]:
            return seen, lines, reader
    raise AssertionError(f"no {text!r} within {timeout_s} s; stderr: {''.join(seen)}")


@pytest.mark.slow
def test_rerun_serve_starts_serves_over_loopback_and_stops_on_ctrl_c():
    environment = dict(os.environ, PYTHONUNBUFFERED="1")
    grpc_port, web_port = _free_ports(2)  # not rerun's 9876 and 9090, which another process may hold
    # A shell's background job ignores SIGINT, and an ignored signal stays ignored across exec, where
    # Python then installs no KeyboardInterrupt handler: give the server the default, as a terminal would.
    process = subprocess.Popen([sys.executable, "-m", "marjam.cli", "run", "approach", "--policy", "hover",
                                "--episodes", "1", "--rerun", "serve", str(grpc_port), str(web_port)],
                               stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=environment,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        lines, rest, reader = _run_until(process, "serving until Ctrl-C", timeout_s=120)
        # rerun names the gRPC endpoint's path itself (/proxy up to 0.46, /relay from 0.47): take the one it prints
        served = [re.search(rf"rerun\+http://127\.0\.0\.1:{grpc_port}/(proxy|relay)\b", line) for line in lines]
        served = [(match.group(0), line) for match, line in zip(served, lines) if match]
        assert served and f"http://localhost:{web_port}/" in served[0][1], "".join(lines)
        url = served[0][0]
        _wait_until_accepting(grpc_port, timeout_s=30)  # the gRPC server answers on loopback
        _wait_until_accepting(web_port, timeout_s=30)  # and so does the web viewer
        # a second run streams into the served one, as into any running viewer
        connect = subprocess.run([sys.executable, "-m", "marjam.cli", "run", "approach", "--policy", "random",
                                  "--episodes", "1", "--rerun", "connect", url],
                                 capture_output=True, text=True, timeout=120)
        assert connect.returncode == 0, connect.stderr
        assert f"streamed 1 episode (seed 1000) to the rerun viewer at {url}" in connect.stderr
        process.send_signal(signal.SIGINT)
        try:
            assert process.wait(timeout=60) == 0
        except subprocess.TimeoutExpired:
            process.kill()
            raise AssertionError(f"still running 60 s after Ctrl-C; stderr: {''.join(list(rest.queue))[-3000:]}") from None
        reader.join(timeout=30)  # the process has closed stderr: the reader has every last line
        assert not reader.is_alive()
        assert "stopped serving" in "".join(rest.queue)
    finally:
        if process.poll() is None:
            process.kill()


def test_human_render_mode_serves_instead_of_hanging_where_no_viewer_can_open():
    environment = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    code = ("import marjam\n"
            "env = marjam.parallel_env('approach', render_mode='human')\n"
            "env.reset(seed=3)\n"
            "while env.agents:\n"
            "    env.step({a: env.action_space(a).sample() for a in env.agents})\n"
            "env.close()\n"
            "print('episode done')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env=environment)
    assert done.returncode == 0, done.stderr
    assert "no viewer can be spawned: serving instead" in done.stderr
    assert "episode done" in done.stdout


def test_an_eve_a_uav_sits_on_is_labelled_on_hover_only_so_the_labels_do_not_overprint(tmp_path):
    from marjam.viz.rerun import LABEL_CLEARANCE_M

    episode, = record_live(tmp_path, policy="heuristic")  # bob_0 flies to where it last saw eve_0
    rows = read_recording(tmp_path / "live.rrd")
    arrays = episode.arrays
    near = np.linalg.norm(arrays["uav_pos"] - arrays["eve_pos"][:, :1], axis=-1).min(-1) <= LABEL_CLEARANCE_M
    assert near.any() and not near.all()  # the episode has both
    shown = {t: row["Points3D:show_labels"] for t, row in rows["/episode_1000/world/eve_0"].items()}
    assert all(shown[t] == [not near[t]] for t in shown)
    assert all(row["Points3D:show_labels"] == [True] for row in rows["/episode_1000/world/bob_0"].values())
