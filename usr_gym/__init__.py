"""usr-gym: batch simulation of underwater snake robots under the fixed-time robust
path-following controller of Shi, Liu and Han (2026), with a Rust core.

Public API:

- :func:`simulate` — one robot, time series of every signal.
- :class:`BatchSimulator` — K robots stepped together in Rust (GIL released).
- :func:`default_config`, :func:`load_config`, :func:`validate_config` — the scenario format.
- :func:`param_specs` — the parameters settable per robot at run time (units, ranges, the
  paper's values).
- :func:`simd_info`, :func:`set_simd_path` — the SIMD dispatch path (``USR_GYM_SIMD``).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util

from . import _core
from .batch import BatchSimulator
from .config import default_config, load_config, validate_config
from .params import ParamSpec, param_specs
from .simulate import simulate

simd_info = _core.simd_info
set_simd_path = _core.set_simd_path


def _version() -> str:
    # the installed distribution's version (pyproject takes it from Cargo.toml, as the
    # extension's own _core.__version__ does); the extension's when no metadata is installed
    try:
        return importlib.metadata.version("usr-gym")
    except importlib.metadata.PackageNotFoundError:
        return str(_core.__version__)


__version__: str = _version()

# Gymnasium environments (usr_gym/PathFollowing-v0), registered when gymnasium is installed
if importlib.util.find_spec("gymnasium") is not None:
    from .envs import register_envs

    register_envs()

__all__ = [
    "BatchSimulator",
    "ParamSpec",
    "__version__",
    "default_config",
    "load_config",
    "param_specs",
    "set_simd_path",
    "simd_info",
    "simulate",
    "validate_config",
]
