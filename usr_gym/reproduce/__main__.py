"""``python -m usr_gym.reproduce --out DIR [--quick] [--seed S]``."""

from __future__ import annotations

import sys

from . import main

sys.exit(main())
