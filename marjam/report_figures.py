"""Moved to `marjam.analysis.figures`; this alias of the old import path is kept for one release."""

import sys

from .analysis import figures as _moved

sys.modules[__name__] = _moved
