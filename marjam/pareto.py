"""Moved to `marjam.analysis.pareto`; this alias of the old import path is kept for one release."""

import sys

from .analysis import pareto as _moved

sys.modules[__name__] = _moved
