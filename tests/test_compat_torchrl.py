"""TorchRL over ``usr_gym/PathFollowing-v0``: ``GymEnv`` / ``GymWrapper`` around the single env and
``GymWrapper`` around the native vector env (``autoreset_mode="disabled"``: TorchRL resets
finished envs itself with a ``reset_mask``; it refuses NEXT_STEP).

Each rollout runs about a thousand env steps with resets on, and checks: ``RewardSum``'s episode
return equals the sum of the rewards, episodes reset (``StepCounter`` restarts), truncation is
not termination, and a TD(0) value target bootstraps at truncations and not at terminations.
"""

import numpy as np
import pytest

pytest.importorskip("torchrl")

import torch
from compat_env import EP_LEN, FAST
from tensordict.nn import TensorDictModule
from torchrl.envs import GymEnv, GymWrapper, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.objectives.value import TD0Estimator

import usr_gym  # noqa: F401 (registers the env id)
from usr_gym.envs import ENV_ID, PathFollowingEnv, PathFollowingVectorEnv

torch.set_num_threads(1)

GAMMA = 0.9


def check_rollout(env, steps):
    """Roll out with random actions; check returns, resets, flags and TD(0) bootstrapping."""
    env = TransformedEnv(env, StepCounter())
    env.append_transform(RewardSum())
    check_env_specs(env)
    torch.manual_seed(0)
    td = env.rollout(steps, break_when_any_done=False)
    if td.ndim == 1:
        td = td.unsqueeze(0)  # (envs, time)
    nxt = td["next"]
    r = nxt["reward"][..., 0].double()
    done = nxt["done"][..., 0]
    term = nxt["terminated"][..., 0]
    trunc = nxt["truncated"][..., 0]
    count = nxt["step_count"][..., 0]
    assert done.sum() >= td.shape[0] * steps // (EP_LEN + 1)  # resets happen
    for e in range(td.shape[0]):
        ret, mag, n = 0.0, 0.0, 0
        for t in range(td.shape[1]):
            ret += float(r[e, t])
            mag += abs(float(r[e, t]))
            n += 1
            assert int(count[e, t]) == n  # restarts after every episode end
            if done[e, t]:
                # RewardSum accumulates in float32: n - 1 roundings, each at most 2^-24 of a
                # partial sum, so the error is below (n - 1) 2^-24 sum |r| (recursive summation)
                # whatever the cancellation; the 2x covers second-order terms
                tol = 2.0 * max(n - 1, 1) * 2.0**-24 * mag
                assert float(nxt["episode_reward"][e, t, 0]) == pytest.approx(ret, rel=0, abs=tol)
                assert bool(term[e, t]) != bool(trunc[e, t]) or n == EP_LEN
                if not term[e, t]:
                    assert trunc[e, t] and n == EP_LEN
                ret, mag, n = 0.0, 0.0, 0
    assert term.any() and (trunc & ~term).any()

    # TD(0): target = r + gamma * V(s') * (1 - terminated), with s' the last observation
    dim = td["observation"].shape[-1]
    lin = torch.nn.Linear(dim, 1)
    value = TensorDictModule(lin, in_keys=["observation"], out_keys=["state_value"])
    est = TD0Estimator(gamma=GAMMA, value_network=value, shifted=False)
    with torch.no_grad():
        out = est(td.clone())
        v = lin(td["observation"])[..., 0]
        v_next = lin(nxt["observation"])[..., 0]
    want = nxt["reward"][..., 0] + GAMMA * v_next * (~term).float() - v
    torch.testing.assert_close(out["advantage"][..., 0], want, rtol=1e-4, atol=1e-4)
    bootstrapped = trunc & ~term
    assert torch.all(v_next[bootstrapped].abs() > 0)  # the truncation target uses V(s')


def test_gymenv_over_the_registered_single_env():
    env = GymEnv(ENV_ID, **FAST)
    assert env.batch_size == torch.Size([])
    check_rollout(env, 1000)


def test_gymwrapper_over_the_single_env():
    check_rollout(GymWrapper(PathFollowingEnv(**FAST)), 600)


def test_gymwrapper_over_the_native_vector_env():
    venv = PathFollowingVectorEnv(4, autoreset_mode="disabled", **FAST)
    env = GymWrapper(venv)
    assert env.batch_size == torch.Size([4])
    check_rollout(env, 250)  # 1000 env steps


def test_the_native_vector_env_matches_the_single_env_under_torchrl():
    """Env i of the vector env seeded s is the single env seeded s + i, through TorchRL too."""
    venv = GymWrapper(PathFollowingVectorEnv(2, autoreset_mode="disabled", **FAST))
    single = GymWrapper(PathFollowingEnv(**FAST))
    venv.set_seed(5)
    single.set_seed(6)
    acts = np.random.default_rng(0).uniform(-1, 1, (EP_LEN, 2, 5))
    a = torch.as_tensor(acts, dtype=torch.float32)
    tv, ts = venv.reset(), single.reset()
    torch.testing.assert_close(tv["observation"][1], ts["observation"])
    for t in range(EP_LEN):
        tv = venv.step(tv.set("action", a[t]))
        ts = single.step(ts.set("action", a[t, 1]))
        torch.testing.assert_close(tv["next", "observation"][1], ts["next", "observation"])
        torch.testing.assert_close(tv["next", "reward"][1], ts["next", "reward"])
        tv, ts = tv["next"], ts["next"]


def test_torchrl_refuses_next_step_autoreset_with_a_message():
    with pytest.raises(RuntimeError, match="SAME_STEP or DISABLED"):
        GymWrapper(PathFollowingVectorEnv(2, **FAST))
