#!/usr/bin/env python3
"""A random policy and the scripted expert on every env family, printing success per task.

  PYTHONPATH=build/release/python /usr/bin/python3 tools/python/examples/random_and_expert.py [--episodes 10]
"""
import argparse

import numpy as np

import qmp

ap = argparse.ArgumentParser()
ap.add_argument("--episodes", type=int, default=10, help="episodes per task")
ap.add_argument("--threads", type=int, default=2)
args = ap.parse_args()

for name in qmp.env_names():
    n_task = qmp.make(name).spec.n_task
    env = qmp.make(name, num_envs=n_task * args.episodes, seed=0, threads=args.threads)
    rng = np.random.default_rng(0)

    def random_policy(obs):
        return rng.uniform(-1, 1, (env.num_envs, env.spec.act_dim)).astype(np.float32)

    results = {"random": qmp.evaluate(env, random_policy), "expert": qmp.evaluate(env, qmp.expert(env))}
    print(f"{name}: {n_task} tasks, {args.episodes} episodes each, obs_dim {env.spec.obs_dim}, "
          f"act_dim {env.spec.act_dim}, {env.spec.max_episode_steps} steps per episode")
    print(f"  {'task':<36} {'random':>7} {'expert':>7}")
    for r, e in zip(results["random"], results["expert"]):
        print(f"  {r['name']:<36} {r['success_rate']:>7.2f} {e['success_rate']:>7.2f}")
    mean = {k: np.mean([t["success_rate"] for t in v]) for k, v in results.items()}
    print(f"  {'mean':<36} {mean['random']:>7.2f} {mean['expert']:>7.2f}")
