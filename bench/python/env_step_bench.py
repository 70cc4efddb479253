#!/usr/bin/env python3
"""Env steps/s through the Python API against the C++ loop, side by side in one run.

Both loops step the same env (qmp.make(family, num_envs=N, threads=T)) on the same cycled
blocks of uniform random actions: the C++ loop calls BatchEnv::step back to back inside the
module (GIL released); the Python loop is `obs, r, term, trunc, info = env.step(a)` per step,
what a Gymnasium-style user writes. The measurements alternate, and the best of --repeats is
reported for each, so drift in the machine's load hits both alike.

  PYTHONPATH=build/release/python /usr/bin/python3 bench/python/env_step_bench.py
      [--envs maze,reacher,point] [--num-envs 4096] [--threads 2] [--seconds 2] [--repeats 5]
"""
import argparse
import sys
import time

import numpy as np

import qmp


def python_loop(env, blocks, steps):
    k = len(blocks)
    step = env.step
    t0 = time.perf_counter()
    for s in range(steps):
        step(blocks[s % k])
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--envs", default="maze,reacher,point")
    ap.add_argument("--num-envs", type=int, default=4096)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=2.0, help="target seconds per measurement")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    print(f"qmp Python API vs C++ loop: N = {args.num_envs}, threads = {args.threads}, best of {args.repeats}")
    print(f"{'env':<8} {'C++ env steps/s':>16} {'Python env steps/s':>19} {'overhead':>9} {'us/step py-C++':>15}")
    worst = 0.0
    for name in args.envs.split(","):
        env = qmp.make(name, num_envs=args.num_envs, seed=0, threads=args.threads)
        rng = np.random.default_rng(0)
        blocks = rng.uniform(-1, 1, (16, args.num_envs, env.spec.act_dim)).astype(np.float32)
        env.reset()
        # Calibrate the step count to about --seconds on the C++ loop.
        steps = 8
        while True:
            t = env._env._cxx_loop(blocks, steps)
            if t > 0.2 or steps > 1 << 20:
                break
            steps *= 2
        steps = max(8, int(steps * args.seconds / max(t, 1e-9)))
        best_c = best_py = float("inf")
        for _ in range(args.repeats):
            best_c = min(best_c, env._env._cxx_loop(blocks, steps))
            best_py = min(best_py, python_loop(env, blocks, steps))
        c_rate = args.num_envs * steps / best_c
        py_rate = args.num_envs * steps / best_py
        overhead = best_py / best_c - 1
        worst = max(worst, overhead)
        print(f"{name:<8} {c_rate:>16.4g} {py_rate:>19.4g} {100 * overhead:>8.1f}% {1e6 * (best_py - best_c) / steps:>15.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
