"""Gymnasium's vector infos: dicts of arrays in which each key ``k`` has a boolean mask ``_k``
(which envs it holds a value for); built, merged, subset and split per env."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["_merge", "_take", "_unbatch", "_unbatch_all", "_with_mask"]


def _with_mask(values: Mapping[str, Any], mask: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {}
    # one copy of the mask per key: the rows of one fresh array (distinct memory each)
    masks = np.empty((len(values), *np.shape(mask)), dtype=np.bool_)
    masks[...] = mask
    for (k, v), m in zip(values.items(), masks, strict=True):
        if type(v) is not np.ndarray and isinstance(v, Mapping):
            v = _with_mask(v, mask)
        out[k] = v
        mk = _MASK_KEYS.get(k)
        if mk is None:
            mk = _MASK_KEYS.setdefault(k, f"_{k}")
        out[mk] = m
    return out


_MASK_KEYS: dict[str, str] = {}
"""The mask key ``_<key>`` of each info key seen (built once per key)."""


def _merge(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """Masked infos ``a`` and ``b`` combined; where both have a key, ``b`` wins under its mask."""
    out = dict(a)
    for k, v in b.items():
        if k.startswith("_"):
            continue
        mk = f"_{k}"
        if k not in a:
            out[k], out[mk] = v, b[mk]
        elif isinstance(v, Mapping):
            out[k] = _merge(a[k], v)
            out[mk] = a[mk] | b[mk]
        else:
            m = b[mk]
            av = np.asarray(a[k])
            bv = np.asarray(v)
            arr = av.astype(np.result_type(av, bv), copy=True)
            arr[m] = bv[m]
            out[k], out[mk] = arr, a[mk] | m
    return out


def _unbatch(info: Mapping[str, Any], i: int) -> dict[str, Any]:
    """The info of env ``i`` from a masked vector info (numpy scalars become Python scalars)."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k.startswith("_"):
            continue
        mask = info.get(f"_{k}")
        if mask is not None and not mask[i]:
            continue
        if isinstance(v, Mapping):
            out[k] = _unbatch(v, i)
        else:
            x = v[i]
            out[k] = x.item() if isinstance(x, np.generic) else x
    return out


def _unbatch_all(info: Mapping[str, Any], n: int) -> list[dict[str, Any]]:
    """``[_unbatch(info, i) for i in range(n)]``, converting each 1-D numeric array once.

    The same dicts as :func:`_unbatch` (tested): a 1-D numeric array goes to Python scalars with
    one ``tolist()`` instead of ``n`` indexings and ``item()`` calls; masks are read once; other
    values (rows of 2-D arrays, object arrays, sequences) are indexed per env as before.
    """
    outs: list[dict[str, Any]] = [{} for _ in range(n)]
    for k, v in info.items():
        if k.startswith("_"):
            continue
        mask = info.get(f"_{k}")
        keep = [True] * n if mask is None else [bool(m) for m in mask]
        if isinstance(v, Mapping):
            vals = _unbatch_all(v, n)
        elif isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind in "biuf":
            vals = v.tolist()
        else:
            vals = [x.item() if isinstance(x, np.generic) else x for x in (v[i] for i in range(n))]
        for out, kept, val in zip(outs, keep, vals, strict=True):
            if kept:
                out[k] = val
    return outs


def _take(info: Mapping[str, Any], ids: np.ndarray) -> dict[str, Any]:
    """The masked vector info restricted to the envs ``ids``, in that order."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        out[k] = _take(v, ids) if isinstance(v, Mapping) else np.asarray(v)[ids]
    return out
