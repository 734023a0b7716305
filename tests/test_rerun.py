"""rerun logging, stored episodes, replay and the static figure."""

import os
import queue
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
from marjam.rerun_log import EpisodeLogger, open_recording


def read_recording(path):
    """{entity path: {(episode, slot): {column: value}}} of every time-indexed row of an .rrd file."""
    rows = {}
    for chunk in RrdReader(path).store().stream():
        if chunk.is_static:
            rows.setdefault(str(chunk.entity_path), {})
            continue
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n]
        slots = batch.column("slot").to_pylist()
        episodes = batch.column("episode").to_pylist()
        columns = {n: batch.column(n).to_pylist() for n in names}
        entity = rows.setdefault(str(chunk.entity_path), {})
        for i, key in enumerate(zip(episodes, slots)):
            entity.setdefault(key, {}).update({n: columns[n][i] for n in names if columns[n][i] is not None})
    return rows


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
    for path in ("/world/alice", "/world/bob_0", "/world/eve_0", "/world/eve_0/estimate", "/world/vessel",
                 "/world/sea", "/world/boxes/alice", "/world/links/data", "/world/links/bob_0",
                 "/plots/secrecy/total", "/plots/secrecy/eve_0", "/plots/rate/mu", "/plots/power/bob_0",
                 "/plots/budget/alice", "/plots/energy/total", "/plots/reward/reward"):
        assert path in rows, path
    assert sorted(slot for _, slot in rows["/world/alice"]) == list(range(101))  # the reset and 100 slots
    assert len(rows["/plots/secrecy/total"]) == 100
    # the same episode in a plain PettingZoo loop, acting as the recording's policy did
    env = marjam.parallel_env("approach")
    env.reset(seed=1000)
    policy, _ = make_policy("random", "approach", seed=0)
    for slot in range(1, 38):
        actions = policy.act(env.simulator.obs_alice, env.simulator.obs_bobs, env.simulator.state)[0]
        infos = env.step(dict(zip(env.possible_agents, actions)))[4]
    logged = rows["/world/bob_0"][(0, 37)]["Points3D:positions"][0]
    np.testing.assert_allclose(logged, infos["alice"]["positions"]["bob_0"], rtol=1e-6)
    assert rows["/plots/secrecy/total"][(0, 37)]["Scalars:scalars"][0] == pytest.approx(
        infos["alice"]["secrecy_rate"], rel=1e-9)
    np.testing.assert_allclose(episode.uav_pos[37, 1], infos["alice"]["positions"]["bob_0"])


def test_a_replayed_episode_gives_the_recording_that_logging_it_live_gave(tmp_path):
    episodes = record_live(tmp_path, episodes=2)
    for episode in episodes:
        save_episode(episode, tmp_path / "episodes")
    assert main(["replay", str(tmp_path / "episodes"), "--rerun", "save", str(tmp_path / "replay.rrd")]) == 0
    live, replay = read_recording(tmp_path / "live.rrd"), read_recording(tmp_path / "replay.rrd")
    assert live.keys() == replay.keys()
    for path in ("/world/alice", "/world/eve_0", "/world/eve_0/estimate", "/world/vessel"):
        assert live[path].keys() == replay[path].keys()
        for key, row in live[path].items():
            for column in ("Points3D:positions", "Boxes3D:centers", "Boxes3D:quaternions"):
                if column in row:
                    assert row[column] == replay[path][key][column], (path, key, column)
    assert {episode for episode, _ in replay["/world/alice"]} == {0, 1}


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
    from marjam.learning import Trainer, TrainConfig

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
    first = {a: rows[f"/world/{a}"][(0, 0)] for a in agents}
    assert [first[a]["Points3D:labels"] for a in agents] == [[a] for a in agents]
    colours = [first[a]["Points3D:colors"][0] for a in agents]
    assert len(set(colours)) == len(agents)
    assert len({tuple(first[a]["Points3D:positions"][0]) for a in agents}) == len(agents)
    assert all(f"/world/links/bob_{j}" in rows for j in range(3))


def test_the_png_is_drawn_at_its_size_and_is_not_blank(tmp_path):
    import matplotlib.image

    episode, = record_live(tmp_path)
    save_episode(episode, tmp_path / "episodes")
    png = tmp_path / "episode.png"
    assert main(["replay", str(tmp_path / "episodes"), "--png", str(png)]) == 0
    image = matplotlib.image.imread(png)
    assert image.shape[:2] == (500, 1200)
    assert image[..., :3].std() > 0.05  # lines and text on white, not one flat colour


def test_eval_stores_episodes_that_replay_reads(tmp_path, capsys):
    out = tmp_path / "eps"
    assert main(["eval", "--policy", "hover", "--scenario", "approach", "--episodes", "2", "--seed", "7",
                 "--save-episodes", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["episode_7.npz", "episode_8.npz"]
    assert main(["replay", str(out), "--seed", "8", "--png", str(tmp_path / "e8.png")]) == 0
    assert (tmp_path / "e8.png").is_file()


@pytest.mark.parametrize("argv", [["replay", "/no/such/dir", "--png", "x.png"], ["replay", "."],
                                  ["run", "approach", "--policy", "hover", "--rerun", "nowhere"],
                                  ["run", "approach", "--policy", "hover", "--rerun", "save"],
                                  ["run", "approach", "--policy", "hover", "--rerun", "spawn", "extra"]])
def test_bad_rerun_and_replay_input_exits_2(argv, capsys):
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err


def _run_until(process, text, timeout_s):
    """The process's stderr lines up to one containing `text`, read on a thread so that a silent
    process fails the test after `timeout_s` instead of hanging it."""
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in process.stderr], daemon=True).start()
    seen, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            seen.append(lines.get(timeout=max(0.0, deadline - time.monotonic())))
        except queue.Empty:
            break
        if text in seen[-1]:
            return seen, lines
    raise AssertionError(f"no {text!r} within {timeout_s} s; stderr: {''.join(seen)}")


def test_rerun_serve_starts_serves_over_loopback_and_stops_on_ctrl_c():
    environment = dict(os.environ, PYTHONUNBUFFERED="1")
    # A shell's background job ignores SIGINT, and an ignored signal stays ignored across exec, where
    # Python then installs no KeyboardInterrupt handler: give the server the default, as a terminal would.
    process = subprocess.Popen([sys.executable, "-m", "marjam.cli", "run", "approach", "--policy", "hover",
                                "--episodes", "1", "--rerun", "serve"], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                               text=True, env=environment,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        lines, rest = _run_until(process, "serving until Ctrl-C", timeout_s=120)
        assert any("rerun+http://127.0.0.1:9876/proxy" in line for line in lines)
        with socket.create_connection(("127.0.0.1", 9876), timeout=5):  # the gRPC server answers on loopback
            pass
        # a second run streams into the served one, as into any running viewer
        connect = subprocess.run([sys.executable, "-m", "marjam.cli", "run", "approach", "--policy", "random",
                                  "--episodes", "1", "--rerun", "connect", "rerun+http://127.0.0.1:9876/proxy"],
                                 capture_output=True, text=True, timeout=120)
        assert connect.returncode == 0, connect.stderr
        process.send_signal(signal.SIGINT)
        try:
            assert process.wait(timeout=60) == 0
        except subprocess.TimeoutExpired:
            process.kill()
            raise AssertionError(f"still running 60 s after Ctrl-C; stderr: {''.join(list(rest.queue))[-3000:]}") from None
        time.sleep(0.2)  # the reader thread drains the last lines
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
