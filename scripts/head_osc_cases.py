"""The head-oscillation metric against the episode head swing on Table 3's three initial cases.

Runs the default configuration (the paper's parameters) for 60 s from each case and prints the
cross-track settling time, ``head_swing_rms`` (the spread of the head angle over the episode,
including the initial turn) and ``head_osc_rms`` (the oscillation about the head's centred
one-period moving mean after ``metrics.head_osc_skip``; docs/model.md, "Metrics").

    python scripts/head_osc_cases.py
"""

from usr_gym.batch import BatchSimulator

print("| case | settling_time (s) | head_swing_rms (rad) | head_osc_rms (rad) |")
print("|---|---|---|---|")
for case in (1, 2, 3):
    sim = BatchSimulator({"initial": {"case": case}}, num_envs=1)
    sim.step(60_000)  # 60 s at dt = 1 ms
    m = sim.metrics()
    print(
        f"| {case} | {m['settling_time'][0]:.2f} | {m['head_swing_rms'][0]:.4f} "
        f"| {m['head_osc_rms'][0]:.4f} |"
    )
