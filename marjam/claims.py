"""Moved to `marjam.analysis.claims`; this alias of the old import path is kept for one release."""

import sys

from .analysis import claims as _moved

sys.modules[__name__] = _moved
