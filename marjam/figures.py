"""Moved to `marjam.episode_figure`; this alias of the old import path is kept for one release."""

import sys

from . import episode_figure as _moved

sys.modules[__name__] = _moved
