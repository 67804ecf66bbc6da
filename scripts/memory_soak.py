"""Long-run memory check: resident memory must stay flat over 10^7 robot-steps with resets.

Steps a :class:`~usr_gym.envs.PathFollowingVectorEnv` (64 robots by default, 50 integration
steps per decision, 1 s episodes, so every robot is reset and reconfigured every 20 decisions
with a new scenario: random / sinusoid / circle / waypoint paths, 3 to 16 links, all four
controllers, joint failures, currents) and, with ``--roundtrip-every N``, every N decisions
pickles and unpickles the env and steps the copy once (a checkpoint round trip). Resident
memory (``VmRSS``) is read after a warm-up (``--warmup`` robot-steps), sampled during the run
and read at the end; "flat" means under 1 MB growth from the warm-up to the end, and the peak
of the second half of the samples under 1 MB above the peak of the first half (the allocator's
working set swings by a few MB without growing). A robot-step is one integration step of one
robot (``dt`` = 1 ms). Prints one JSON object.

    nice -n 19 .venv/bin/python scripts/memory_soak.py                    # 10^7 robot-steps
    nice -n 19 .venv/bin/python scripts/memory_soak.py --roundtrip-every 50 --warmup 2e6
    nice -n 19 .venv/bin/python scripts/memory_soak.py --robot-steps 2e6  # quicker
"""

from __future__ import annotations

import argparse
import gc
import json
import pickle
import platform
import time

import numpy as np

import usr_gym
from usr_gym.envs import PathFollowingVectorEnv


def rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--robot-steps", type=float, default=1e7)
    p.add_argument("--warmup", type=float, default=1e6, help="robot-steps before the baseline")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--decision-interval", type=float, default=0.05, help="s (50 steps of 1 ms)")
    p.add_argument("--episode", type=float, default=1.0, help="max_episode_time, s")
    p.add_argument("--roundtrip-every", type=int, default=0, help="decisions; 0 = never")
    p.add_argument("--num-threads", type=int, default=1)
    p.add_argument("--samples", type=int, default=40, help="RSS samples after the warm-up")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    env = PathFollowingVectorEnv(
        a.num_envs,
        decision_interval=a.decision_interval,
        max_episode_time=a.episode,
        path=("random", "sinusoid", "circle", "waypoints", "line"),
        n_links=(3, 10, 16),
        controller=("fixed_time", "ref1", "ref2", "pd"),
        disturbance=("external", "composite"),
        joint_failure=("none", "random"),
        torque_limit=(0.0, 5.0),
        current=0.5,
        num_threads=a.num_threads,
    )
    per_step = a.num_envs * env.n_inner_steps
    total_steps = int(np.ceil(a.robot_steps / per_step))
    warm_steps = int(np.ceil(a.warmup / per_step))
    sample_every = max(1, (total_steps - warm_steps) // max(a.samples, 1))
    rng = np.random.default_rng(a.seed)
    env.reset(seed=a.seed)

    rss_start = rss_kb()
    baseline = None
    samples: list[tuple[int, int]] = []
    resets = 0
    roundtrips = 0
    robot_steps = 0
    t0 = time.perf_counter()
    for t in range(total_steps):
        _obs, _r, _te, _tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        robot_steps += per_step
        resets += int(np.count_nonzero(info.get("_scenario", ())))
        if a.roundtrip_every and (t + 1) % a.roundtrip_every == 0:
            clone = pickle.loads(pickle.dumps(env))
            clone.step(rng.uniform(-1, 1, env.action_space.shape))
            del clone
            roundtrips += 1
        if t + 1 == warm_steps:
            gc.collect()
            baseline = rss_kb()
            samples.append((robot_steps, baseline))
        elif baseline is not None and (t + 1 - warm_steps) % sample_every == 0:
            samples.append((robot_steps, rss_kb()))
    gc.collect()
    end = rss_kb()
    if baseline is None:
        baseline = end
    samples.append((robot_steps, end))
    xs = np.array([s[0] for s in samples], dtype=float)
    ys = np.array([s[1] for s in samples], dtype=float)
    slope = float(np.polyfit(xs / 1e6, ys, 1)[0]) if len(samples) > 2 else 0.0
    # the allocator's working set swings by a few MB (pickle round trips allocate a whole second
    # env): a leak shows as the peak rising, so compare the peaks of the two halves too
    h = max(1, len(ys) // 2)
    peak_first, peak_last = int(ys[:h].max()), int(ys[h:].max() if len(ys) > h else ys.max())
    out = {
        "robot_steps": robot_steps,
        "warmup_robot_steps": warm_steps * per_step,
        "decisions": total_steps,
        "robots": a.num_envs,
        "integration_steps_per_decision": env.n_inner_steps,
        "episode_resets": resets,
        "pickle_roundtrips": roundtrips,
        "rss_kb_at_start": rss_start,
        "rss_kb_after_warmup": baseline,
        "rss_kb_at_end": end,
        "rss_growth_kb_after_warmup": end - baseline,
        "rss_max_kb_after_warmup": int(ys.max()),
        "rss_min_kb_after_warmup": int(ys.min()),
        "rss_peak_kb_first_half": peak_first,
        "rss_peak_kb_second_half": peak_last,
        "rss_slope_kb_per_million_robot_steps": round(slope, 3),
        "rss_samples_kb": [[int(x), int(y)] for x, y in samples],
        "wall_seconds": round(time.perf_counter() - t0, 1),
        "num_threads": a.num_threads,
        "usr_gym": usr_gym.__version__,
        "python": platform.python_version(),
        "flat": end - baseline < 1024 and peak_last - peak_first < 1024,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
