"""Moved to `marjam.analysis.upper_bound`; this alias of the old import path is kept for one release."""

import sys

from .analysis import upper_bound as _moved

sys.modules[__name__] = _moved
