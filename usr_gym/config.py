"""The scenario format: a nested dict (or a TOML file with the same sections).

Sections: ``robot``, ``current``, ``current_schedule``, ``gait``, ``suppression``, ``path``,
``guidance``, ``heading``, ``observer``, ``controller``, ``trigger``, ``disturbance``,
``initial``, ``divergence``, ``metrics``, ``faults`` and the top-level ``dt`` and
``fast_math``. Missing keys take their defaults (the paper's values where it gives them);
unknown keys, wrong types and out-of-range values raise ``ValueError`` / ``TypeError`` naming
the dotted key. ``docs/config.md`` lists every key with its unit.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the same parser, as the tomli package (a 3.10-only dependency)
    import tomli as tomllib

from . import _core

ConfigLike = Mapping[str, Any] | str | os.PathLike[str] | None


def default_config() -> dict[str, Any]:
    """The complete default configuration (every key) as a nested dict."""
    return json.loads(_core.default_config_json())


def _check_json_safe(obj: Any, path: str) -> None:
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{path or 'config'}: keys must be strings, got {k!r}")
            _check_json_safe(v, f"{path}.{k}" if path else k)
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            _check_json_safe(v, f"{path}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"{path}: must be a finite number, got {obj}")
    elif obj is None or isinstance(obj, str | bool | int | float):
        return
    elif hasattr(obj, "item") and callable(obj.item):  # numpy scalars
        _check_json_safe(obj.item(), path)
    else:
        raise TypeError(f"{path}: unsupported value of type {type(obj).__name__}")


def _to_plain(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_to_plain(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item) and not isinstance(obj, str | bytes):
        return obj.item()
    return obj


def load_config(config: ConfigLike = None, **overrides: Any) -> dict[str, Any]:
    """Read a configuration from a dict, a TOML file path, or ``None`` (defaults).

    ``overrides`` are dotted keys, e.g. ``load_config(None, **{"gait.alpha": 0.05})``.
    The result is validated and has every key filled in.
    """
    if config is None:
        cfg: dict[str, Any] = {}
    elif isinstance(config, str | os.PathLike):
        with open(config, "rb") as f:
            cfg = tomllib.load(f)
    elif isinstance(config, Mapping):
        cfg = json.loads(json.dumps(_to_plain(config))) if config else {}
    else:
        raise TypeError(
            f"config must be a dict, a TOML file path or None, got {type(config).__name__}"
        )
    for dotted, value in overrides.items():
        node = cfg
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise TypeError(f"{dotted}: '{p}' is not a section")
        node[leaf] = value
    return validate_config(cfg)


def validate_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Validate ``config`` and return it with every default filled in."""
    return json.loads(_core.validate_config_json(config_json(config)))


def config_json(config: ConfigLike) -> str:
    """JSON text of a config (dict, TOML path or None), as the Rust core reads it."""
    if config is None:
        return "{}"
    if isinstance(config, str | os.PathLike):
        with open(config, "rb") as f:
            config = tomllib.load(f)
    if not isinstance(config, Mapping):
        raise TypeError(
            f"config must be a dict, a TOML file path or None, got {type(config).__name__}"
        )
    _check_json_safe(config, "")
    return json.dumps(_to_plain(config), allow_nan=False)
