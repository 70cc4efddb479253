# Bad input raises a Python exception naming what is wrong; nothing reaches the env.
import numpy as np
import pytest

import qmp


@pytest.fixture
def env():
    e = qmp.make("point", num_envs=4, seed=0)
    e.reset()
    return e


def test_unknown_env_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown env 'nope'.*maze.*reacher.*point"):
        qmp.make("nope")


def test_unknown_and_bad_options():
    with pytest.raises(ValueError, match="bogus"):
        qmp.make("point", bogus=1)
    with pytest.raises(ValueError, match="obs_hand"):
        qmp.make("reacher", obs_hand=7)
    with pytest.raises(Exception, match="no_such_file.toml"):
        qmp.make("maze", maze="no_such_file.toml")
    with pytest.raises(TypeError, match="option"):
        qmp.make("point", tasks=[1, 2])


@pytest.mark.parametrize("kwargs,match", [({"num_envs": 0}, "num_envs"), ({"num_envs": 2.5}, "num_envs"),
                                           ({"num_envs": 1 << 30}, "num_envs"), ({"seed": -1}, "seed"),
                                           ({"threads": -2}, "threads")])
def test_bad_make_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        qmp.make("point", **kwargs)


def test_wrong_dtype(env):
    with pytest.raises(TypeError, match="float32.*float64"):
        env.step(np.zeros((4, 2)))
    with pytest.raises(TypeError, match="numpy float32 array"):
        env.step([[0.0, 0.0]] * 4)


@pytest.mark.parametrize("shape", [(4,), (4, 3), (3, 2), (2, 4), (4, 2, 1), ()])
def test_wrong_shape(env, shape):
    with pytest.raises(ValueError, match=r"shape \(num_envs, act_dim\) = \(4, 2\)"):
        env.step(np.zeros(shape, np.float32))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions(env, bad):
    a = np.zeros((4, 2), np.float32)
    a[2, 1] = bad
    obs = env.step(np.zeros((4, 2), np.float32))[0]
    before = obs.copy()
    with pytest.raises(ValueError, match=r"actions\[2, 1\] is (nan|inf)"):
        env.step(a)
    np.testing.assert_array_equal(obs, before)  # refused before the env stepped


def test_step_before_reset():
    e = qmp.make("point", num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        e.step(np.zeros((2, 2), np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        qmp.expert(e)()


def test_reset_options_and_bad_seed(env):
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"x": 1})
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed="1")


def test_expert_needs_an_env():
    with pytest.raises(TypeError, match="qmp.make"):
        qmp.expert("maze")


def test_train_errors(tmp_path):
    with pytest.raises(ValueError, match="method"):
        qmp.train(env="point", method="no-such-method", out=tmp_path / "a")
    with pytest.raises(ValueError, match="no_such_key"):
        qmp.train(env="point", method="qmp", out=tmp_path / "b", sets={"sac.no_such_key": 1})
