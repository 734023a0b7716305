"""Animations of stored episodes: `marjam.viz.figure`'s figure drawn slot by slot.

One frame per slot: frame k shows the episode after slot k (k = 1 .. N, so N frames), played at
`fps` frames per second (default FPS: 10 slots a second, a 100-slot episode in 10 s).  Two
formats, by the file's suffix:

- ``.mp4``: H.264 through matplotlib's `FFMpegWriter`, with the ffmpeg binary that the
  imageio-ffmpeg package ships (``pip install 'marjam[video]'``), never one on the PATH;
- ``.gif``: matplotlib's `PillowWriter` (Pillow comes with matplotlib; nothing more needed).

The file is written whole to a temporary folder and then moved into place atomically
(`marjam.files.atomic_write`), as every file marjam writes.
"""

import tempfile
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
from matplotlib.animation import FFMpegWriter, PillowWriter

from .figure import DPI, FIGURE_SIZE_IN, draw_episode, episode_canvas
from ..errors import InvalidInput
from ..files import atomic_write

FPS = 10
SUFFIXES = (".mp4", ".gif")


def _ffmpeg_exe():
    """The ffmpeg binary of imageio-ffmpeg; `InvalidInput` naming the extra where it is missing."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise InvalidInput("an .mp4 needs the ffmpeg that imageio-ffmpeg ships, which is not installed: "
                           "pip install 'marjam[video]' (a .gif needs nothing more)") from None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as exc:  # the package without a binary for this platform
        raise InvalidInput(f"an .mp4 needs the ffmpeg that imageio-ffmpeg ships: {exc}; "
                           "pip install --force-reinstall 'marjam[video]'") from None


def check_video_file(path, what="video"):
    """Before any work: `path` names a format written here (.mp4 or .gif) that this installation
    can write; `InvalidInput` saying what to do otherwise.  Returns the suffix."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise InvalidInput(f"{what} {path}: an animation is written as .mp4 or .gif, "
                           f"not {suffix or 'a file without a suffix'}")
    if suffix == ".mp4":
        _ffmpeg_exe()
    return suffix


def episode_video(episode, path, fps=FPS, size_in=FIGURE_SIZE_IN, dpi=DPI):
    """Write an animation of `episode` to `path` (.mp4 or .gif, see the module): frame k is
    `draw_episode` after slot k, for k = 1 .. N, at `fps` frames per second; `size_in` inches at
    `dpi` (default 1200 x 500 pixels).  Returns `path`."""
    suffix = check_video_file(path)
    if not fps > 0:
        raise InvalidInput(f"video {path}: fps must be positive, got {fps}")
    if suffix == ".mp4":
        # even sides for H.264's yuv420p (what players expect): pad an odd frame by one pixel
        writer = FFMpegWriter(fps=fps, codec="h264", extra_args=["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
        settings = {"animation.ffmpeg_path": _ffmpeg_exe()}
    else:
        writer, settings = PillowWriter(fps=fps), {}
    fig = episode_canvas(size_in, dpi)
    try:
        draw_episode(fig, episode, slot=episode.slots)
        fig.tight_layout()  # once, for the fullest frame: the axes then stay put from frame to frame
        with tempfile.TemporaryDirectory() as folder, matplotlib.rc_context(settings):
            partial = Path(folder) / f"video{suffix}"
            with writer.saving(fig, str(partial), dpi):
                for slot in range(1, episode.slots + 1):
                    draw_episode(fig, episode, slot=slot)
                    writer.grab_frame()
            atomic_write(path, partial.read_bytes())
    finally:
        plt.close(fig)
    return path
