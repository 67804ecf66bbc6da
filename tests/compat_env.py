"""The short-episode env settings shared by the tests through RL libraries (SB3, TorchRL,
PufferLib): 10-decision episodes of 0.1 s, random initial states and a 0.3 m cross-track limit,
so that episodes end both ways (terminated off track, truncated by time)."""

FAST = {
    "config": {"dt": 0.002},
    "decision_interval": 0.1,
    "max_episode_time": 1.0,
    "max_cross_track": 0.3,
    "initial": "random",
}
EP_LEN = 10
