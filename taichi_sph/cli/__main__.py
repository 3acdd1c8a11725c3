"""``python -m taichi_sph.cli``."""

import sys

from . import main

sys.exit(main())
