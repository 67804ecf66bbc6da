"""Fuzz the env with random actions over the whole action box under extreme scenarios.

Every robot-decision gets a random action (uniform in the box, its corners, far outside it, or
a per-step switch between them) in one of several scenario groups: ocean currents at the
largest allowed speed, model perturbation 0.5, joint lock/limp failures early in the episode,
torque saturation, every controller, 2 to 64 links, every path kind and disturbance, random
initial states, accepted-but-extreme observer/controller gains that overflow, and a group with
widened action ranges whose corner drives robots to divergence. A
fraction of the steps also sends poisoned actions (NaN, inf, wrong shape, wrong dtype), which
must raise ValueError/TypeError and leave the env untouched.

Counted: non-finite values in observations, rewards and info arrays; observations outside the
observation space; non-finite values the core handed to the env (the env's ``_finite`` guard
is wrapped to count what it would have had to replace); diverged / off-track / finished
episodes; rejected poisoned inputs and whether they changed anything. Prints one JSON object.

    nice -n 19 .venv/bin/python scripts/fuzz_actions.py            # 10^5 robot-decisions
    nice -n 19 .venv/bin/python scripts/fuzz_actions.py --actions 20000 --num-envs 8
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from typing import Any

import numpy as np

import usr_gym
import usr_gym.envs.vector as vector_mod
from usr_gym.envs import PathFollowingVectorEnv

MODES = ("gait+suppression+trigger", "gait", "suppression+gait", "trigger", "gait+trigger")
FAULTS_EARLY = {"faults": {"time_min": 0.02, "time_max": 0.4}}  # within a 0.5 s episode

GROUPS: dict[str, dict[str, Any]] = {
    "paper_defaults": {},
    "currents_max": {"current": 2.0, "initial": "random", "path": ("random", "sinusoid", "line")},
    "perturbation_links": {"perturbation": 0.5, "n_links": (2, 3, 5, 10, 20, 40, 64)},
    "faults": {
        "config": FAULTS_EARLY,
        "joint_failure": ("lock", "limp", "random"),
        "torque_limit": (0.01, 2.0),
        "n_links": (3, 10),
    },
    "controllers_disturbances": {
        "controller": ("fixed_time", "ref1", "ref2", "pd"),
        "disturbance": ("none", "external", "state", "composite"),
        "path": ("random", "line", "sinusoid", "circle", "waypoints"),
    },
    "everything_at_once": {
        "config": FAULTS_EARLY,
        "current": 2.0,
        "perturbation": 0.5,
        "n_links": (2, 4, 10, 25, 64),
        "controller": ("fixed_time", "ref1", "ref2", "pd"),
        "disturbance": ("none", "external", "state", "composite"),
        "path": ("random", "line", "sinusoid", "circle", "waypoints"),
        "initial": "random",
        "joint_failure": ("none", "lock", "limp"),
        "torque_limit": (0.01, 5.0),
    },
    "overflowing_gains": {
        # accepted but extreme gains: the observer overflows within a few steps, the robot is
        # flagged as diverged and frozen at its last finite state, and reset
        "config": {"observer": {"a_1": 1.5e6, "eta": 1e3}, "controller": {"eta_tilde": 1e3}},
        "controller": ("fixed_time", "ref1", "ref2", "pd"),
        "n_links": (3, 10),
    },
    "wide_ranges_diverging": {
        # the core's own limits: large amplitudes with small phase shifts diverge
        "action_ranges": {"alpha": (0.0, 0.5), "omega": (0.1, 6.0), "beta": (0.05, 3.0)},
        "n_links": (3, 10, 20),
        "current": 1.0,
        "max_episode_time": 4.0,  # divergence takes a second or two
    },
}


class Counter:
    """Wraps the env's ``_finite`` guard: counts the non-finite values the core reported."""

    def __init__(self) -> None:
        self.calls = 0
        self.nonfinite = 0
        self._orig = vector_mod._finite

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.calls += 1
        self.nonfinite += int(np.size(x) - np.count_nonzero(np.isfinite(x)))
        return self._orig(x)


def draw_actions(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    kind = rng.integers(5)
    if kind == 0:  # uniform in the box
        a = rng.uniform(-1.0, 1.0, shape)
    elif kind == 1:  # the box's corners
        a = rng.choice([-1.0, 1.0], shape)
    elif kind == 2:  # far outside (clipped), up to float32's largest finite values
        a = rng.choice([-1.0, 1.0], shape) * 10.0 ** rng.uniform(0.0, 38.0, shape)
    elif kind == 3:  # a mix per element
        a = np.where(rng.random(shape) < 0.5, rng.uniform(-1, 1, shape), rng.choice([-1, 1], shape))
    else:  # tiny values and signed zeros
        a = rng.choice([-0.0, 0.0, 1e-30, -1e-30, 1.0 - 1e-7, -1.0 + 1e-7], shape)
    return a.astype(np.float32)


def poisoned(rng: np.random.Generator, shape: tuple[int, int]) -> tuple[Any, type]:
    k, d = shape
    a = rng.uniform(-1, 1, shape)
    case = rng.integers(6)
    if case == 0:
        a[rng.integers(k), rng.integers(d)] = np.nan
        return a, ValueError
    if case == 1:
        a[rng.integers(k), rng.integers(d)] = rng.choice([np.inf, -np.inf])
        return a, ValueError
    if case == 2:
        return a[:, :-1] if d > 1 else a[:-1], ValueError  # wrong action size / num_envs
    if case == 3:
        return np.concatenate([a, a[:1]]), ValueError  # one env too many
    if case == 4:
        return a.astype(np.complex64), TypeError
    return a.astype(str), TypeError


def fuzz(total: int, num_envs: int, interval: float, seed: int, threads: int | None) -> dict:
    counter = Counter()
    vector_mod._finite = counter
    rng = np.random.default_rng(seed)
    per_group = total // len(GROUPS)
    out: dict[str, Any] = {"groups": {}}
    totals = dict.fromkeys(
        (
            "robot_decisions",
            "autoresets",
            "robot_steps",
            "obs_nonfinite",
            "reward_nonfinite",
            "info_nonfinite",
            "obs_out_of_bounds",
            "episodes_ended",
            "diverged",
            "off_track",
            "success",
            "truncated",
            "clipped_actions",
            "robot_decisions_with_failed_joint",
            "poisoned_inputs",
            "poisoned_rejected_cleanly",
        ),
        0,
    )
    t0 = time.perf_counter()
    for g, (name, opts) in enumerate(GROUPS.items()):
        kw = {
            "decision_interval": interval,
            "max_episode_time": 0.5,
            "num_threads": threads,
            **opts,
        }
        # every action mode gets an equal share of the group's decisions
        steps = -(-per_group // (num_envs * len(MODES)))
        c = dict.fromkeys(totals, 0)
        done_decisions = 0
        m = 0
        while done_decisions < per_group:
            mode = MODES[m % len(MODES)]
            m += 1
            env = PathFollowingVectorEnv(num_envs, action_mode=mode, **kw)
            env.reset(seed=seed * 1000 + g * 100 + m)
            shape = env.action_space.shape
            corner = None
            if name == "wide_ranges_diverging" and "alpha" in env.action_names:
                # largest amplitude, fastest, smallest phase shift: |e^T phi| beyond validity
                idx = [env.action_names.index(n) for n in ("alpha", "omega", "beta")]
                corner = (np.array(idx), np.array([1.0, 1.0, -1.0], np.float32))
            for _ in range(steps):
                if done_decisions >= per_group:
                    break
                if rng.random() < 0.02:
                    bad, exc = poisoned(rng, shape)
                    before = env.sim.get_state()
                    c["poisoned_inputs"] += 1
                    try:
                        env.step(bad)
                    except exc:
                        c["poisoned_rejected_cleanly"] += int(env.sim.get_state() == before)
                a = draw_actions(rng, shape)
                if corner is not None:  # fault injection: every 4th robot mostly at the corner
                    hold = rng.random(num_envs) < 0.9
                    hold[1::4] = hold[2::4] = hold[3::4] = False
                    a[np.ix_(hold, corner[0])] = corner[1]
                obs, rew, term, trunc, info = env.step(a)
                c["robot_decisions_with_failed_joint"] += int(
                    np.count_nonzero(env.sim.state()["failure"] > 0)
                )
                # a NEXT_STEP autoreset step ignores that robot's action (and resets it)
                resets = int(np.count_nonzero(info.get("_scenario", np.zeros(num_envs, bool))))
                done_decisions += num_envs - resets
                c["robot_decisions"] += num_envs - resets
                c["autoresets"] += resets
                c["robot_steps"] += num_envs * env.n_inner_steps
                c["obs_nonfinite"] += int(obs.size - np.count_nonzero(np.isfinite(obs)))
                c["reward_nonfinite"] += int(rew.size - np.count_nonzero(np.isfinite(rew)))
                for key, v in info.items():
                    if key.startswith("_") or isinstance(v, dict):
                        continue
                    v = np.asarray(v)
                    if v.dtype.kind == "f":
                        c["info_nonfinite"] += int(v.size - np.count_nonzero(np.isfinite(v)))
                c["obs_out_of_bounds"] += int(
                    np.count_nonzero((obs < env._obs_low) | (obs > env._obs_high))
                )
                done = term | trunc
                c["episodes_ended"] += int(done.sum())
                c["diverged"] += int(np.count_nonzero(np.asarray(info["diverged"]) & term))
                c["off_track"] += int(np.count_nonzero(np.asarray(info["off_track"]) & term))
                c["success"] += int(np.count_nonzero(np.asarray(info["success"]) & term))
                c["truncated"] += int(trunc.sum())
                c["clipped_actions"] += int(np.count_nonzero(info["action_clipped"]))
            env.close()
        out["groups"][name] = c
        for k in totals:
            totals[k] += c[k]
    vector_mod._finite = counter._orig
    out["totals"] = totals
    out["core_nonfinite_values_seen_by_env_guard"] = counter.nonfinite
    out["env_guard_calls"] = counter.calls
    out["wall_seconds"] = round(time.perf_counter() - t0, 1)
    out["settings"] = {
        "actions": total,
        "num_envs": num_envs,
        "decision_interval": interval,
        "max_episode_time": "0.5 s (4 s in wide_ranges_diverging)",
        "seed": seed,
        "num_threads": threads,
        "action_modes": MODES,
        "usr_gym": usr_gym.__version__,
        "python": platform.python_version(),
    }
    out["ok"] = (
        totals["obs_nonfinite"] == 0
        and totals["reward_nonfinite"] == 0
        and totals["info_nonfinite"] == 0
        and totals["obs_out_of_bounds"] == 0
        and counter.nonfinite == 0
        and totals["poisoned_rejected_cleanly"] == totals["poisoned_inputs"]
    )
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--actions", type=int, default=100_000, help="robot-decisions in total")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--decision-interval", type=float, default=0.01, help="s per decision")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-threads", type=int, default=None)
    a = p.parse_args()
    res = fuzz(a.actions, a.num_envs, a.decision_interval, a.seed, a.num_threads)
    print(json.dumps(res, indent=2))
    raise SystemExit(0 if res["ok"] else 1)


if __name__ == "__main__":
    main()
