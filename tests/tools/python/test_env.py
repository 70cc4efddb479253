# The vector-env semantics of qmp.make: shapes and dtypes, auto-reset and final_obs, the
# zero-copy views, seeds and threads.
import numpy as np
import pytest

import qmp

FAMILIES = ["maze", "reacher", "manipulation", "point"]


def data_ptr(a):
    return a.__array_interface__["data"][0]


@pytest.mark.parametrize("name", FAMILIES)
def test_reset_and_step_shapes(name):
    env = qmp.make(name, num_envs=10, seed=3, threads=1)
    s = env.spec
    assert s.name == name and s.num_envs == 10 and env.num_envs == 10
    assert s.obs_dim > 0 and s.act_dim > 0 and s.n_task > 0 and s.max_episode_steps > 0
    assert len(s.task_names) == s.n_task and all(isinstance(t, str) and t for t in s.task_names)
    assert s.obs_low.shape == (s.obs_dim,) and s.obs_high.shape == (s.obs_dim,)
    assert np.all(s.obs_low <= s.obs_high)
    np.testing.assert_array_equal(s.act_low, -np.ones(s.act_dim, np.float32))
    np.testing.assert_array_equal(s.act_high, np.ones(s.act_dim, np.float32))

    obs, info = env.reset()
    assert obs.shape == (10, s.obs_dim) and obs.dtype == np.float32
    np.testing.assert_array_equal(info["task_id"], np.arange(10) % s.n_task)  # round-robin
    assert np.all(obs >= s.obs_low) and np.all(obs <= s.obs_high)

    actions = np.zeros((10, s.act_dim), np.float32)
    obs2, reward, terminated, truncated, info = env.step(actions)
    assert obs2.shape == (10, s.obs_dim) and obs2.dtype == np.float32
    assert reward.shape == (10,) and reward.dtype == np.float32
    for a in (terminated, truncated, info["success"], info["invalid"]):
        assert a.shape == (10,) and a.dtype == np.bool_
    assert info["final_obs"].shape == (10, s.obs_dim) and info["final_obs"].dtype == np.float32
    assert info["task_id"].dtype == np.int32 and info["elapsed"].dtype == np.int32
    assert not info["invalid"].any()


def test_autoreset_and_final_obs():
    # Zero actions: the point stays at its start, so at the time-out final_obs is the start and
    # obs is the next episode's (new random) start.
    env = qmp.make("point", num_envs=16, seed=1, max_steps=3)
    obs, _ = env.reset()
    start = obs.copy()
    zero = np.zeros((16, 2), np.float32)
    for k in range(2):
        obs, _, terminated, truncated, info = env.step(zero)
        assert not truncated.any() and not terminated.any()
        np.testing.assert_array_equal(info["final_obs"], obs)  # nothing ended: s' is obs
        np.testing.assert_array_equal(info["elapsed"], k + 1)
    obs, _, terminated, truncated, info = env.step(zero)
    assert truncated.all() and not terminated.any()
    np.testing.assert_array_equal(info["final_obs"], start)
    assert not np.array_equal(obs, start)  # reset inside the step
    np.testing.assert_array_equal(info["elapsed"], 0)


def test_termination_reports_success():
    env = qmp.make("point", num_envs=8, seed=2)
    expert = qmp.expert(env)
    obs, _ = env.reset()
    ended = np.zeros(8, bool)
    for _ in range(env.spec.max_episode_steps):
        obs, _, terminated, truncated, info = env.step(expert(obs))
        assert np.all(info["success"][terminated])  # the point task ends on success
        ended |= terminated
    assert ended.all()


def test_reacher_reports_subgoal_and_stages():
    # The Reacher's expert completes all three stages of every task: stages counts them up to 3,
    # and the step that completes an episode reached a subgoal.
    env = qmp.make("reacher", num_envs=10, seed=3)
    expert = qmp.expert(env)
    obs, _ = env.reset()
    best = np.zeros(10, np.int64)
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(expert(obs))
        assert info["stages"].dtype == np.uint8 and info["subgoal"].dtype == np.bool_
        assert np.all(info["stages"] <= 3)
        assert np.all(info["subgoal"][terminated]) and np.all(info["stages"][terminated] == 3)
        best = np.maximum(best, info["stages"])
    np.testing.assert_array_equal(best, 3)


def test_views_are_zero_copy_stable_and_read_only():
    env = qmp.make("maze", num_envs=64, seed=0)
    obs, info = env.reset()
    p_obs, p_task = data_ptr(obs), data_ptr(info["task_id"])
    rng = np.random.default_rng(0)
    before = obs.copy()
    obs2, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, (64, 2)).astype(np.float32))
    assert obs2 is obs and data_ptr(obs2) == p_obs and data_ptr(info["task_id"]) == p_task
    assert not np.array_equal(obs, before)  # the same memory, new contents
    p_final = data_ptr(info["final_obs"])
    _, _, _, _, info = env.step(rng.uniform(-1, 1, (64, 2)).astype(np.float32))
    assert data_ptr(info["final_obs"]) == p_final
    for a in (obs, reward, terminated, truncated, info["final_obs"], info["success"]):
        assert not a.flags.writeable and not a.flags.owndata
        with pytest.raises(ValueError):
            a[0] = 0


def test_view_outlives_env():
    env = qmp.make("point", num_envs=4, seed=0)
    obs, _ = env.reset()
    want = obs.copy()
    del env
    import gc
    gc.collect()
    np.testing.assert_array_equal(obs, want)  # the capsule keeps the C++ env alive


def test_strided_actions_are_accepted():
    env = qmp.make("point", num_envs=4, seed=0)
    env.reset()
    wide = np.zeros((4, 4), np.float32)
    wide[:, ::2] = 0.5
    env.step(wide[:, ::2])  # not C-contiguous: copied, not refused


def run(env, steps, seed):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset()
    out = [obs.copy()]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, (env.num_envs, env.spec.act_dim)).astype(np.float32))
        out.append(np.concatenate([obs.ravel(), reward]))
    return out


@pytest.mark.parametrize("name", FAMILIES)
def test_one_seed_one_trajectory_for_any_threads(name):
    before = qmp._qmp.omp_max_threads()
    a = run(qmp.make(name, num_envs=70, seed=5, threads=1), 20, 0)
    b = run(qmp.make(name, num_envs=70, seed=5, threads=2), 20, 0)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert qmp._qmp.omp_max_threads() == before  # threads= is the env's, not the process's


def test_reset_seed():
    env = qmp.make("point", num_envs=8, seed=0)
    o0 = env.reset()[0].copy()
    o0_again = env.reset(seed=0)[0].copy()
    np.testing.assert_array_equal(o0, o0_again)
    old_view = env.reset()[0]
    o1, _ = env.reset(seed=1)
    assert env.seed == 1 and not np.array_equal(o0, o1)
    np.testing.assert_array_equal(qmp.make("point", num_envs=8, seed=1).reset()[0], o1)
    assert old_view.shape == (8, 2)  # a view of the old env stays valid


def test_options_reach_the_family():
    assert qmp.make("point", num_envs=4, tasks=3).spec.n_task == 3
    assert qmp.make("point", num_envs=4, max_steps=7).spec.max_episode_steps == 7
    assert qmp.make("reacher", num_envs=2, obs_hand=True).spec.obs_dim == qmp.make("reacher", num_envs=2).spec.obs_dim + 3
    assert sorted(qmp.env_names()) == sorted(FAMILIES)


def test_threads_step_envs_concurrently_and_one_env_is_guarded():
    import threading
    envs = [qmp.make("maze", num_envs=256, seed=s) for s in range(2)]
    zero = np.zeros((256, 2), np.float32)
    for e in envs:
        e.reset()
    errors = []

    def work(e):
        try:
            for _ in range(50):
                e.step(zero)
        except Exception as ex:  # noqa: BLE001 - collected and checked below
            errors.append(ex)

    ts = [threading.Thread(target=work, args=(e,)) for e in envs]  # one env each: no error
    [t.start() for t in ts]
    [t.join() for t in ts]
    assert errors == []
    ts = [threading.Thread(target=work, args=(envs[0],)) for _ in range(4)]  # one env shared
    [t.start() for t in ts]
    [t.join() for t in ts]
    assert all(isinstance(e, RuntimeError) and "in use by another thread" in str(e) for e in errors)
