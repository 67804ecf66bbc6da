import pytest

import usr_gym


@pytest.fixture(scope="session", autouse=True)
def sb3_log_dir(tmp_path_factory):
    """SB3's default logger folder inside pytest's temporary directory: each ``learn()`` without
    a logger otherwise makes a new ``SB3-<date>`` folder in the system's temporary directory."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3_logs")))
        yield


@pytest.fixture(scope="session")
def default_run():
    """The default scenario for 40 s, recorded every 10 steps (shared by several tests)."""
    return usr_gym.simulate(None, duration=40.0, record_every=10)
