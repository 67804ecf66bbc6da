"""The PufferLib adapter ``usr_gym.puffer.PufferPathFollowing``: PufferLib's buffer contract.

The buffer tests run without PufferLib: they lay the buffers out as PufferLib's ``Serial``
vectorisation does (one preallocated set, each env writing into its slice of rows) and check that
every result lands in place and equals the native vector env's, over a thousand decisions with
resets. The last test drives the adapter through PufferLib's own vectorisation where PufferLib is
installed.
"""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from compat_env import EP_LEN, FAST
from gymnasium.vector import AutoresetMode

from usr_gym.envs import PathFollowingVectorEnv
from usr_gym.puffer import BUFFER_KEYS, PufferPathFollowing, make_buffers


def serial_layout(n_envs, agents, obs_dim, act_dim):
    """One set of buffers for all envs, and each env's slice of rows (as PufferLib's Serial)."""
    shared = make_buffers(n_envs * agents, obs_dim, act_dim)
    slices = [
        {k: v[j * agents : (j + 1) * agents] for k, v in shared.items()} for j in range(n_envs)
    ]
    return shared, slices


@pytest.mark.parametrize("actions_in_buffer", [True, False])
def test_adapters_write_into_their_slices_of_shared_buffers(actions_in_buffer):
    n_envs, agents = 2, 3
    probe = PathFollowingVectorEnv(1, **FAST)
    d, a = probe.single_observation_space.shape[0], probe.single_action_space.shape[0]
    shared, slices = serial_layout(n_envs, agents, d, a)
    envs = [PufferPathFollowing(agents, buf=slices[j], seed=100 * j, **FAST) for j in range(n_envs)]
    for j, env in enumerate(envs):
        for key in BUFFER_KEYS:
            assert getattr(env, key) is slices[j][key]
            assert np.shares_memory(getattr(env, key), shared[key])
    # the reference: one native vector env over all rows, seeded as the adapters seed them
    ref = PathFollowingVectorEnv(n_envs * agents, autoreset_mode=AutoresetMode.SAME_STEP, **FAST)
    o_ref, _ = ref.reset(seed=[100 * j + i for j in range(n_envs) for i in range(agents)])
    for env in envs:
        _, infos = env.reset()  # the constructor's seed
        assert infos == []
    np.testing.assert_array_equal(shared["observations"], o_ref)

    rng = np.random.default_rng(0)
    ret = np.zeros(n_envs * agents, dtype=np.float32)
    length = np.zeros(n_envs * agents, dtype=int)
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(1000 // (n_envs * agents)):
        acts = rng.uniform(-1, 1, (n_envs * agents, a)).astype(np.float32)
        infos = []
        for j, env in enumerate(envs):
            rows = slice(j * agents, (j + 1) * agents)
            if actions_in_buffer:  # Multiprocessing: actions written into the shared buffer
                shared["actions"][rows] = acts[rows]
                out = env.step(env.actions)
            else:  # Serial: a slice of the batch's actions
                out = env.step(acts[rows])
            assert out[0] is env.observations and out[1] is env.rewards
            infos.append(out[4])
        o_ref, r_ref, te_ref, tr_ref, i_ref = ref.step(acts)
        np.testing.assert_array_equal(shared["observations"], o_ref)
        np.testing.assert_array_equal(shared["rewards"], r_ref.astype(np.float32))
        np.testing.assert_array_equal(shared["terminals"], te_ref)
        np.testing.assert_array_equal(shared["truncations"], tr_ref)
        assert shared["masks"].all()
        ret += shared["rewards"]
        length += 1
        done = te_ref | tr_ref
        reported = {j * agents + d["env"]: d for j, lst in enumerate(infos) for d in lst}
        assert sorted(reported) == np.flatnonzero(done).tolist()
        for row, info in reported.items():
            assert info["episode_return"] == pytest.approx(float(ret[row]), rel=1e-6)
            assert info["episode_length"] == length[row]
            assert info["terminated"] == te_ref[row] and info["truncated"] == tr_ref[row]
            assert info["truncated"] or info["off_track"] or info["success"]
            if info["truncated"] and not info["terminated"]:
                assert length[row] == EP_LEN
            env = envs[row // agents]
            np.testing.assert_array_equal(
                env.final_observations[row % agents], i_ref["final_obs"][row]
            )
            ends["terminated" if info["terminated"] else "truncated"] += 1
            ret[row], length[row] = 0.0, 0
    assert ends["terminated"] > 0 and ends["truncated"] > 0  # resets happen, both ways


def test_allocates_buffers_of_pufferlibs_dtypes_without_buf():
    env = PufferPathFollowing(2, config={"dt": 0.002}, decision_interval=0.1)
    assert env.observations.dtype == np.float32 and env.observations.shape == (2, 48)
    assert env.rewards.dtype == np.float32 and env.terminals.dtype == np.bool_
    assert env.actions.shape == (2, 5) and env.actions.dtype == np.float32
    assert env.masks.all() and env.num_agents == 2
    assert env.observation_space.shape == (2, 48) and env.action_space.shape == (2, 5)
    env.reset(seed=1)
    obs, rew, term, trunc, infos = env.step(np.zeros((2, 5), np.float32))
    assert obs.shape == (2, 48) and rew.shape == (2,) and infos == []
    assert not term.any() and not trunc.any()
    env.close()


def test_bad_buffers_raise_naming_the_buffer():
    good = make_buffers(2, 48, 5)
    with pytest.raises(ValueError, match="'rewards'"):
        PufferPathFollowing(2, buf={**good, "rewards": np.zeros(2)}, **FAST)  # float64
    with pytest.raises(ValueError, match="'observations'"):
        PufferPathFollowing(2, buf={**good, "observations": np.zeros((3, 48), np.float32)}, **FAST)
    with pytest.raises(ValueError, match="missing 'masks'"):
        PufferPathFollowing(2, buf={k: v for k, v in good.items() if k != "masks"}, **FAST)
    with pytest.raises(TypeError, match="buf must be a dict"):
        PufferPathFollowing(2, buf=[1, 2], **FAST)
    with pytest.raises(TypeError, match="autoreset_mode"):
        PufferPathFollowing(2, autoreset_mode="next_step", **FAST)


@pytest.mark.parametrize("backend", ["Serial", "Multiprocessing"])
def test_pufferlib_vectorisation(backend):
    pytest.importorskip("pufferlib")
    import pufferlib.vector

    vecenv = pufferlib.vector.make(
        PufferPathFollowing,
        backend=getattr(pufferlib.vector, backend),
        num_envs=2,
        env_kwargs={"num_envs": 2, **FAST},
        **({"num_workers": 2} if backend == "Multiprocessing" else {}),
    )
    vecenv.async_reset(0)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(300):
        obs, _, term, trunc, _, _, masks = vecenv.recv()
        assert obs.shape == (4, 48) and np.isfinite(obs).all() and masks.all()
        episodes += int(term.sum() + (trunc & ~term).sum())
        vecenv.send(rng.uniform(-1, 1, (4, 5)).astype(np.float32))
    vecenv.close()
    assert episodes >= 4 * (300 // EP_LEN) // 2


def test_trains_a_few_iterations_with_pufferlibs_vectorisation():
    """A Gaussian policy and value trained (advantage actor-critic, 3 iterations of 64 steps) on
    batches from ``pufferlib.vector.Multiprocessing``; the returns logged from the infos equal
    the sums of the rewards received."""
    pytest.importorskip("pufferlib")
    torch = pytest.importorskip("torch")
    import pufferlib.vector

    torch.manual_seed(0)
    torch.set_num_threads(1)
    vecenv = pufferlib.vector.make(
        PufferPathFollowing,
        backend=pufferlib.vector.Multiprocessing,
        num_envs=2,
        num_workers=2,
        env_kwargs={"num_envs": 2, **FAST},
    )
    policy = torch.nn.Sequential(torch.nn.Linear(48, 32), torch.nn.Tanh(), torch.nn.Linear(32, 6))
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    before = [p.detach().clone() for p in policy.parameters()]
    try:
        logged = _train(vecenv, policy, opt, torch)
    finally:
        vecenv.close()
    assert logged >= 4 * (3 * 64 // (EP_LEN + 1)) - 4
    assert any(not torch.equal(a, b) for a, b in zip(before, policy.parameters(), strict=True))


def _train(vecenv, policy, opt, torch):
    vecenv.async_reset(0)
    ret = np.zeros(4, dtype=np.float32)
    logged = 0
    for _ in range(3):
        logps, values, rewards, dones = [], [], [], []
        for t in range(65):
            obs, rew, term, trunc, infos, _, _ = vecenv.recv()
            ret += rew
            done = term | trunc
            for info in infos:
                assert info["episode_length"] <= EP_LEN
                logged += 1
            # every finished row's return was reported (rows of a worker are its env's robots)
            assert sum(i["episode_return"] for i in infos) == pytest.approx(
                float(ret[done].sum()), rel=1e-5, abs=1e-6
            )
            ret[done] = 0.0
            if t > 0:  # the results of the previous step's actions
                rewards.append(torch.as_tensor(rew))
                dones.append(torch.as_tensor(done, dtype=torch.float32))
            out = policy(torch.as_tensor(obs))
            dist = torch.distributions.Normal(out[:, :5], 0.5)
            act = dist.sample()
            logps.append(dist.log_prob(act).sum(-1))
            values.append(out[:, 5])
            vecenv.send(act.clamp(-1, 1).numpy())
        # one-step advantage: r_t + gamma V(s_t+1) (1 - done_t) - V(s_t)
        v = torch.stack(values)
        r, d = torch.stack(rewards), torch.stack(dones)
        target = r + 0.9 * v[1:].detach() * (1 - d)
        adv = target - v[:-1]
        loss = -(torch.stack(logps)[:-1] * adv.detach()).mean() + 0.5 * (adv**2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        assert torch.isfinite(loss)
    return logged
