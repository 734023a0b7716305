"""`marjam replay --video`: the episode figure animated, one frame per slot, as .mp4 (the ffmpeg
imageio-ffmpeg ships) or .gif (Pillow); the figure's drawing after any slot (`draw_episode`)."""

import itertools
import sys

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import short_episode

from marjam.cli import main
from marjam.viz.figure import draw_episode, episode_canvas
from marjam.viz.video import check_video_file, episode_video
from marjam.episodes import save_episode
from marjam.errors import InvalidInput

SLOTS = 4
SMALL = {"size_in": (4.0, 2.0), "dpi": 50}  # 200 x 100 pixels: enough to tell frames apart, fast to draw


@pytest.fixture(scope="module")
def episode():
    return short_episode("random", SLOTS)


@pytest.fixture
def saved(episode, tmp_path):
    return save_episode(episode, tmp_path / "episodes")


def frames_of(path):
    return [frame.astype(int) for frame in iio.imiter(path)]


def assert_it_moves(frames):
    """Each frame differs from the one before it in both panels, below the title (whose slot
    counter alone would differ): the tracks grow on the left, the secrecy curve on the right."""
    for before, after in itertools.pairwise(frames):
        change = np.abs(after - before)[20:]  # rows 0-19: the title
        width = change.shape[1]
        assert change[:, :width // 2].mean() > 0.2 and change[:, width // 2:].mean() > 0.2


def test_an_mp4_has_one_frame_per_slot_at_fps_and_moves_with_no_ffmpeg_on_the_path(episode, tmp_path, monkeypatch):
    mp4 = tmp_path / "episode.mp4"
    with monkeypatch.context() as patched:
        patched.setenv("PATH", str(tmp_path))  # imageio-ffmpeg's own binary, not one the machine has
        assert episode_video(episode, mp4, fps=5, **SMALL) == mp4
    frames = frames_of(mp4)
    assert len(frames) == SLOTS
    assert frames[0].shape == (100, 200, 3)
    assert iio.immeta(mp4)["fps"] == 5
    assert_it_moves(frames)


def test_a_gif_has_one_frame_per_slot_at_fps_and_moves(episode, tmp_path):
    gif = tmp_path / "episode.gif"
    episode_video(episode, gif, fps=5, **SMALL)
    frames = frames_of(gif)
    assert len(frames) == SLOTS
    assert frames[0].shape == (100, 200, 3)
    assert iio.immeta(gif)["duration"] == 200  # ms a frame: 1000 / fps
    assert_it_moves(frames)


def test_replay_video_animates_the_episode_and_says_how(saved, tmp_path, capsys):
    gif = tmp_path / "out" / "episode.gif"
    assert main(["replay", str(saved), "--video", str(gif), "--fps", "2"]) == 0
    assert f"wrote the animation of episode seed 7 to {gif} ({SLOTS} frames, one per slot, at 2 a second)" \
        in capsys.readouterr().err
    frames = frames_of(gif)
    assert len(frames) == SLOTS and frames[0].shape == (500, 1200, 3)  # the --png figure's size
    assert iio.immeta(gif)["duration"] == 500


def test_the_drawing_after_slot_k_holds_k_slots_on_the_whole_episodes_axes(episode):
    fig = episode_canvas(**SMALL)
    draw_episode(fig, episode)
    limits = [(ax.get_xlim(), ax.get_ylim()) for ax in fig.axes] + [fig.axes[0].get_zlim()]
    assert "slot" not in fig._suptitle.get_text()  # the PNG's title: no slot counter
    for k in range(1, SLOTS + 1):
        draw_episode(fig, episode, slot=k)
        trajectories, secrecy = fig.axes
        assert [(ax.get_xlim(), ax.get_ylim()) for ax in fig.axes] + [trajectories.get_zlim()] == limits
        assert len(secrecy.lines[0].get_xdata()) == k
        alice = trajectories.lines[0].get_data_3d()
        np.testing.assert_allclose(np.stack(alice, axis=1), episode.uav_pos[:k + 1, 0])  # rows 0 .. k
        assert fig._suptitle.get_text().endswith(f", slot {k} of {SLOTS} ({k:g} s)")
    with pytest.raises(ValueError, match="outside the episode's slots 1 .. 4"):
        draw_episode(fig, episode, slot=SLOTS + 1)


@pytest.mark.parametrize("name", ["episode.avi", "episode.png", "episode"])
def test_a_video_of_another_format_is_refused_before_any_work(name, saved, tmp_path, capsys):
    with pytest.raises(InvalidInput, match=r"written as \.mp4 or \.gif"):
        check_video_file(tmp_path / name)
    assert main(["replay", str(saved), "--video", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert f"--video {tmp_path / name}: an animation is written as .mp4 or .gif" in err and "Traceback" not in err
    assert not (tmp_path / name).exists()


def test_an_mp4_without_the_video_extra_names_the_extra_and_a_gif_still_works(saved, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # `import imageio_ffmpeg` raises ImportError
    assert main(["replay", str(saved), "--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "pip install 'marjam[video]'" in err
    assert not (tmp_path / "x.mp4").exists()
    assert main(["replay", str(saved), "--video", str(tmp_path / "x.gif")]) == 0
    assert (tmp_path / "x.gif").is_file()
