"""`python -m marjam.cli`, as the `marjam` command."""

import sys

from . import main

sys.exit(main())
