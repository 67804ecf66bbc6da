import pytest

import usr_gym


@pytest.fixture(scope="session")
def default_run():
    """The default scenario for 40 s, recorded every 10 steps (shared by several tests)."""
    return usr_gym.simulate(None, duration=40.0, record_every=10)
