#!/usr/bin/python3
"""Summarises `qmp eval --json` files (one per run) by group: a markdown table of the mean
success over tasks per run, averaged over the group's runs, with a 95% percentile-bootstrap
interval over runs, and the mean success per task.

  tools/eval_table.py NAME=GLOB [NAME=GLOB ...] [--score success|subgoal|stages] [--reps N] [--seed S]

e.g. tools/eval_table.py qmp='evals/qmp-*.json' separated='evals/separated-*.json' --score subgoal
--score picks the per-task field: success_rate (default), subgoal_rate (envs of several stages:
the Reacher under the authors' rule) or stages_mean (stages completed per episode; not a rate).
The bootstrap resamples runs (seeds) with replacement, N times (default 20000), from seed S.
"""
import argparse
import glob
import json
import random
import sys


FIELDS = {"success": "success_rate", "subgoal": "subgoal_rate", "stages": "stages_mean"}


def load(path, field):
    try:
        with open(path) as f:
            doc = json.load(f)
        tasks = doc["tasks"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        sys.exit(f"eval_table: {path}: not a `qmp eval --json` file ({e})")
    try:
        return [float(t[field]) for t in tasks]
    except (KeyError, TypeError, ValueError):
        sys.exit(f"eval_table: {path}: a task lacks '{field}' (subgoal_rate and stages_mean are written for envs of "
                 "several stages, by qmp builds from 2026-12-22 on)")


def bootstrap_interval(values, reps, seed):
    """95% percentile interval of the mean of `values`, resampled with replacement."""
    rng = random.Random(seed)
    n = len(values)
    means = sorted(sum(values[rng.randrange(n)] for _ in range(n)) / n for _ in range(reps))
    return means[int(0.025 * reps)], means[max(int(0.975 * reps) - 1, 0)]


def summarise(name, paths, field, reps, seed):
    per_run = [load(p, field) for p in paths]
    n_task = len(per_run[0])
    if any(len(r) != n_task for r in per_run):
        sys.exit(f"eval_table: {name}: the files have different numbers of tasks")
    run_means = [sum(r) / n_task for r in per_run]
    lo, hi = bootstrap_interval(run_means, reps, seed)
    task_means = [sum(r[k] for r in per_run) / len(per_run) for k in range(n_task)]
    return {"name": name, "runs": len(per_run), "mean": sum(run_means) / len(run_means), "lo": lo, "hi": hi,
            "tasks": task_means}


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("groups", nargs="+", help="NAME=GLOB: the eval JSON files of one group")
    ap.add_argument("--score", choices=sorted(FIELDS), default="success")
    ap.add_argument("--reps", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    rows = []
    for g in a.groups:
        name, sep, pattern = g.partition("=")
        if not sep or not name or not pattern:
            sys.exit(f"eval_table: '{g}': expected NAME=GLOB")
        paths = sorted(glob.glob(pattern))
        if not paths:
            sys.exit(f"eval_table: {name}: no file matches {pattern}")
        rows.append(summarise(name, paths, FIELDS[a.score], a.reps, a.seed))
    n_task = max(len(r["tasks"]) for r in rows)
    label = {"success": "mean success", "subgoal": "mean subgoal success", "stages": "mean stages completed"}[a.score]
    print(f"| group | runs | {label} [95% CI] | " + " | ".join(f"T{k}" for k in range(n_task)) + " |")
    print("|---|---|---|" + "---|" * n_task)
    for r in rows:
        tasks = " | ".join(f"{v:.2f}" for v in r["tasks"])
        print(f"| {r['name']} | {r['runs']} | {r['mean']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}] | {tasks} |")


if __name__ == "__main__":
    main(sys.argv[1:])
