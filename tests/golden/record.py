"""Golden trajectories of the vector env: fixed seeds and random actions, every output recorded.

``python tests/golden/record.py`` writes one compressed ``.npz`` per case next to this file;
``tests/test_golden_env.py`` replays the cases and asserts bit-identical equality. Each case
covers a combination of action mode, reward kind, autoreset mode and episode ends inside the
recording; the actions come from a fixed generator and include finite values outside
``[-1, 1]`` (clipped by the env).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent

CASES: dict[str, dict[str, Any]] = {
    "gait_weighted_next": {
        "k": 3,
        "seed": 1,
        "steps": 22,
        "env": {
            "action_mode": "gait",
            "decision_interval": 0.02,
            "max_episode_steps": 7,
            "autoreset_mode": "NextStep",
        },
    },
    "suppression_weighted_same": {
        "k": 3,
        "seed": [5, 9, 11],
        "steps": 10,
        "reseed_at": 6,
        "env": {
            "action_mode": "suppression",
            "max_episode_time": 2.0,
            "autoreset_mode": "SameStep",
        },
    },
    "trigger_criteria_linear_disabled": {
        "k": 3,
        "seed": 2,
        "steps": 30,
        "env": {
            "action_mode": "trigger",
            "reward": "criteria",
            "decision_interval": 0.02,
            "max_cross_track": 0.33,
            "max_episode_steps": 12,
            "autoreset_mode": "Disabled",
        },
    },
    "gait_suppression_criteria_hinge_next": {
        "k": 4,
        "seed": 3,
        "steps": 12,
        "env": {
            "reward": "criteria",
            "criteria_shape": "hinge",
            "max_episode_steps": 5,
            "episode_stats": True,
            "autoreset_mode": "NextStep",
        },
    },
    "all_weighted_same_offtrack": {
        "k": 3,
        "seed": 4,
        "steps": 30,
        "env": {
            "action_mode": "gait+suppression+trigger",
            "decision_interval": 0.02,
            "max_cross_track": 0.31,
            "max_episode_steps": 9,
            "reward_weights": {"events": 0.5, "effort": 0.02},
            "episode_stats": True,
            "autoreset_mode": "SameStep",
        },
    },
    "default_next_time": {
        "k": 3,
        "seed": 7,
        "steps": 10,
        "full_reset_at": 8,
        "env": {"max_episode_time": 2.5},
    },
}


def _flatten(prefix: str, value: Any, out: dict[str, np.ndarray]) -> None:
    """Every numeric (and string) array of a nested info, under ``prefix/key`` names."""
    if isinstance(value, Mapping):
        for k in sorted(value):
            _flatten(f"{prefix}/{k}", value[k], out)
        return
    arr = np.array(value)
    if arr.dtype == object:
        items = list(arr)
        if any(isinstance(x, np.ndarray) for x in items):  # final_obs: arrays or None
            width = next(x for x in items if isinstance(x, np.ndarray)).shape
            dense = np.zeros((len(items), *width), dtype=np.float32)
            for i, x in enumerate(items):
                if isinstance(x, np.ndarray):
                    dense[i] = x
            out[prefix] = dense
            return
        if any(isinstance(x, Mapping) for x in items):
            raise TypeError(f"{prefix}: unexpected object array of dicts")
        arr = np.array(["" if x is None else str(x) for x in items])
    out[prefix] = arr


def run_case(name: str) -> dict[str, np.ndarray]:
    """Run case ``name`` and return every recorded array by name."""
    from usr_gym.envs import PathFollowingVectorEnv

    case = CASES[name]
    k = case["k"]
    env = PathFollowingVectorEnv(k, num_threads=1, **case["env"])
    rng = np.random.default_rng(1234)
    out: dict[str, np.ndarray] = {}
    obs, info = env.reset(seed=case["seed"])
    out["reset0/obs"] = np.array(obs)
    _flatten("reset0/info", info, out)
    disabled = case["env"].get("autoreset_mode") == "Disabled"
    for t in range(case["steps"]):
        if t == case.get("reseed_at"):
            obs, info = env.reset(seed=[s + 100 for s in case["seed"]])
            out[f"reset{t}/obs"] = np.array(obs)
            _flatten(f"reset{t}/info", info, out)
        if t == case.get("full_reset_at"):
            obs, info = env.reset()
            out[f"reset{t}/obs"] = np.array(obs)
            _flatten(f"reset{t}/info", info, out)
        a = rng.uniform(-1.4, 1.4, env.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, info = env.step(a)
        p = f"step{t:03d}"
        out[f"{p}/action"] = a
        out[f"{p}/obs"] = np.array(obs)
        out[f"{p}/reward"] = np.array(rew)
        out[f"{p}/terminated"] = np.array(term)
        out[f"{p}/truncated"] = np.array(trunc)
        _flatten(f"{p}/info", info, out)
        if disabled and (term | trunc).any():
            obs, info = env.reset(options={"reset_mask": term | trunc})
            out[f"{p}/reset/obs"] = np.array(obs)
            _flatten(f"{p}/reset/info", info, out)
    env.close()
    return out


def pack(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """All arrays as one byte blob plus a JSON index (name, dtype, shape, offset): one
    compressed member instead of thousands of small ones."""
    index, parts, offset = [], [], 0
    for key in sorted(data):
        a = np.ascontiguousarray(data[key])
        raw = a.tobytes()
        index.append([key, a.dtype.str, list(a.shape), offset, len(raw)])
        parts.append(raw)
        offset += len(raw)
    blob = np.frombuffer(b"".join(parts), dtype=np.uint8)
    return {"index": np.array(json.dumps(index)), "blob": blob}


def load(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a file written by :func:`main`."""
    with np.load(path) as f:
        index = json.loads(str(f["index"]))
        blob = f["blob"].tobytes()
    out = {}
    for key, dtype, shape, offset, size in index:
        out[key] = np.frombuffer(blob[offset : offset + size], dtype=np.dtype(dtype)).reshape(shape)
    return out


def main() -> None:
    for name in CASES:
        data = run_case(name)
        np.savez_compressed(HERE / f"{name}.npz", **pack(data))
        ends = sum(
            int(v.sum()) for k, v in data.items() if k.endswith(("/terminated", "/truncated"))
        )
        print(f"{name}: {len(data)} arrays, {ends} episode ends")


if __name__ == "__main__":
    main()
