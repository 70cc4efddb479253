# qmp.expert: the same scripted experts `qmp eval --policy expert` runs. Through qmp.evaluate
# (rl::evaluate's rule: one episode per instance from the reset) they give exactly the CLI's
# success counts for the same env, seed and episodes.
import json
import subprocess

import numpy as np
import pytest

import qmp


# Episodes per task kept small so the test is quick; reacher's expert is the slow one.
@pytest.mark.parametrize("name,episodes", [("point", 20), ("maze", 10), ("reacher", 4)])
def test_expert_matches_qmp_eval(name, episodes, qmp_binary, tmp_path):
    out = tmp_path / "eval.json"
    subprocess.run([qmp_binary, "eval", "--env", name, "--policy", "expert", "--episodes", str(episodes),
                    "--seed", "7", "--json", str(out)], check=True, stdout=subprocess.DEVNULL)
    cli = json.loads(out.read_text())
    n_task = len(cli["tasks"])
    env = qmp.make(name, num_envs=n_task * episodes, seed=7, threads=2)
    got = [t["successes"] for t in qmp.evaluate(env, qmp.expert(env))]
    assert got == [t["successes"] for t in cli["tasks"]]
    if env.spec.n_stages > 1:  # the Reacher: the authors' rule and the stages, as the CLI counts them
        py = qmp.evaluate(env, qmp.expert(env))
        assert [t["subgoal_successes"] for t in py] == [t["subgoal_successes"] for t in cli["tasks"]]
        assert [t["stages_mean"] for t in py] == [t["stages_mean"] for t in cli["tasks"]]
    # The experts solve their tasks (docs/ENVIRONMENTS.md): well above the random floor.
    assert sum(got) / (n_task * episodes) >= 0.8


def test_expert_actions_shape_and_bounds():
    env = qmp.make("maze", num_envs=32, seed=0)
    obs, _ = env.reset()
    a = qmp.expert(env)(obs)
    assert a.shape == (32, 2) and a.dtype == np.float32 and a.flags.writeable
    assert np.all(np.abs(a) <= 1)


def test_expert_follows_reset_with_new_seed():
    env = qmp.make("point", num_envs=8, seed=0)
    expert = qmp.expert(env)
    env.reset(seed=3)  # rebuilds the C++ env: the expert must act on the new one
    obs, _ = env.reset()
    for _ in range(env.spec.max_episode_steps):
        obs, _, terminated, _, _ = env.step(expert(obs))
        if terminated.any():
            return
    pytest.fail("the expert never reached a goal after reset(seed=...)")
