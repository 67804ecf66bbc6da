"""Table 3's initial states: positions, heading and world-frame velocities at t = 0, with and
without an ocean current, and the first step moving the centre of mass at that velocity."""

from __future__ import annotations

import numpy as np
import pytest

import usr_gym

#: Table 3: (px, py, px', py', theta), m, m/s, rad
TABLE3 = {
    1: (-0.5, 0.3, 0.1, -0.1, 0.0),
    2: (0.5, 0.3, -0.1, -0.1, np.pi),
    3: (-0.5, -0.3, 0.1, 0.1, np.pi / 4),
}


@pytest.mark.parametrize("case", [1, 2, 3])
@pytest.mark.parametrize("current", [(0.0, 0.0), (0.1, -0.05)])
def test_table3_case_positions_heading_and_world_velocities(case, current):
    px, py, vx, vy, theta = TABLE3[case]
    run = usr_gym.simulate(
        {"initial": {"case": case}, "current": {"u_x": current[0], "u_y": current[1]}},
        duration=0.005,
        record_every=1,
    )
    assert run["t"][0] == 0.0
    assert run["px"][0] == pytest.approx(px, abs=1e-15)
    assert run["py"][0] == pytest.approx(py, abs=1e-15)
    assert run["theta"][0] == pytest.approx(theta, abs=1e-15)
    # v_t, v_n are relative to the water; Table 3's velocities are world-frame
    th, vt, vn = run["theta"][0], run["v_t"][0], run["v_n"][0]
    world_x = vt * np.cos(th) - vn * np.sin(th) + current[0]
    world_y = vt * np.sin(th) + vn * np.cos(th) + current[1]
    assert world_x == pytest.approx(vx, abs=1e-12)
    assert world_y == pytest.approx(vy, abs=1e-12)
    # the first 1 ms step moves the centre of mass at about that velocity
    dt = run["t"][1] - run["t"][0]
    step_v = np.array([run["px"][1] - run["px"][0], run["py"][1] - run["py"][0]]) / dt
    np.testing.assert_allclose(step_v, [vx, vy], atol=2e-3)
    # every joint starts at rest on zero angle, with zero observer estimates
    assert np.all(run["phi"][0] == 0.0) and np.all(run["v_phi"][0] == 0.0)
    assert np.all(run["zhat_1"][0] == 0.0) and np.all(run["zhat_3"][0] == 0.0)
