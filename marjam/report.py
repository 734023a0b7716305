"""Moved to `marjam.analysis.report`; this alias of the old import path is kept for one release."""

import sys

from .analysis import report as _moved

sys.modules[__name__] = _moved
