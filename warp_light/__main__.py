"""``python -m warp_light``: the warp-light command."""

import sys

from .cli import main

sys.exit(main())
