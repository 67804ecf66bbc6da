"""``python -m usr_gym.bench``: see :mod:`usr_gym.bench`."""

import sys

from . import main

sys.exit(main())
