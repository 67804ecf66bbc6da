"""usr-gym: batch simulation of underwater snake robots under the fixed-time robust
path-following controller of Shi, Liu and Han (2026), with a Rust core.

Public API:

- :func:`simulate` — one robot, time series of every signal.
- :class:`BatchSimulator` — K robots stepped together in Rust (GIL released).
- :func:`default_config`, :func:`load_config`, :func:`validate_config` — the scenario format.
"""

from __future__ import annotations

import importlib.util

from . import _core
from .batch import BatchSimulator
from .config import default_config, load_config, validate_config
from .simulate import simulate

__version__: str = _core.__version__

# Gymnasium environments (usr_gym/PathFollowing-v0), registered when gymnasium is installed
if importlib.util.find_spec("gymnasium") is not None:
    from .envs import register_envs

    register_envs()

__all__ = [
    "BatchSimulator",
    "__version__",
    "default_config",
    "load_config",
    "simulate",
    "validate_config",
]
