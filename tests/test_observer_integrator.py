"""``observer.integrator``: validation and Heun's estimates against RK4's, through the built
module."""

import numpy as np
import pytest

import usr_gym


def test_unknown_integrator_is_a_value_error_naming_the_field():
    with pytest.raises(ValueError, match=r"observer\.integrator"):
        usr_gym.validate_config({"observer": {"integrator": "euler"}})
    assert usr_gym.validate_config(None)["observer"]["integrator"] == "rk4"


def _estimation_errors(integrator: str) -> tuple[float, float]:
    b = usr_gym.BatchSimulator(
        {"observer": {"integrator": integrator}}, num_envs=8, seed=2, num_threads=1
    )
    b.step(5000)
    s = b.state()
    return (
        float(np.max(np.abs(s["zhat_1"] - s["phi"]))),
        float(np.max(np.abs(s["zhat_3"] - s["d"]))),
    )


def test_heun_estimates_as_well_as_rk4_within_a_factor():
    e1_rk4, e3_rk4 = _estimation_errors("rk4")
    e1_heun, e3_heun = _estimation_errors("heun")
    assert e1_heun <= 1.5 * e1_rk4 + 1e-6
    assert e3_heun <= 1.5 * e3_rk4 + 1e-3
