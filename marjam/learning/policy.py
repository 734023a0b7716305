"""Moved to `marjam.learning.trained`; this alias of the old import path is kept for one release."""

import sys

from . import trained as _moved

sys.modules[__name__] = _moved
