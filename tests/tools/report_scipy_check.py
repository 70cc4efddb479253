#!/usr/bin/python3
"""qmp report's statistics against independent computations with numpy and scipy.

  tests/tools/report_scipy_check.py PATH/TO/qmp

Writes synthetic run directories (2 methods with 7 and 9 runs, 4 tasks of very different
difficulty, 5 evaluations, success rates in steps of 0.1 so that ties occur, as in real
evaluations; every third run's task 2 flips between 0 and 1), runs `qmp report --format json`
on them and checks:
  - IQM against scipy.stats.trim_mean(scores, 0.25) over runs x tasks;
  - mean, median (of the task means), optimality gap, per-task means, profile fractions,
    and the normalised AUC (numpy trapezoid) against numpy;
  - P(X > Y) against scipy.stats.mannwhitneyu's U / (n m), averaged over tasks;
  - the stratified-bootstrap CI of the mean and the IQM against a numpy stratified bootstrap
    with another generator (agreement within Monte Carlo error), and a plain bootstrap that
    ignores the tasks, which must give a visibly wider interval here (so the stratification
    is really there);
  - with --tasks 3,1, the same statistics over those two tasks' columns alone, labelled 3 and 1;
  - with --window 0.6 (the last 3 evaluations), the window's mean, IQM, per-task means and
    P(X > Y) against numpy/scipy, and its count of runs whose policy changed (the success rates
    rise over the evaluations here) against a numpy parametric bootstrap of Pearson's X^2:
    every run numpy finds far below the 0.01 level is counted, none far above it.
Exits 0 when all hold, 1 naming the first that does not.
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from scipy import stats

STEPS = [10000, 20000, 30000, 40000, 50000]
TASK_P = [0.95, 0.6, 0.3, 0.05]  # per-task success probability at the last evaluation
EPISODES = 10


def normalised_auc(r):
    """Trapezoid area under each run's curve per task over the span: r is (runs x steps x tasks)."""
    trapz = getattr(np, "trapezoid", None) or np.trapz
    return trapz(r, x=STEPS, axis=1) / (STEPS[-1] - STEPS[0])


def make_runs(root, method, n_runs, rng, shift):
    runs = []
    for seed in range(n_runs):
        d = os.path.join(root, method, f"seed{seed}")
        os.makedirs(d)
        with open(os.path.join(d, "config.toml"), "w") as f:
            f.write(f'[env]\nname = "toy"\n\n[train]\nmethod = "{method}"\nseed = {seed}\n\n'
                    f'[eval]\nepisodes = {EPISODES}\n')
        rows = []
        for k, _ in enumerate(STEPS):
            frac = (k + 1) / len(STEPS)
            p = np.clip(np.array(TASK_P) * frac + shift, 0, 1)
            rows.append(rng.binomial(EPISODES, p) / EPISODES)
        rows = np.array(rows)  # (steps x tasks)
        if seed % 3 == 0:  # a policy that flips between all and nothing on task 2
            rows[:, 2] = [k % 2 for k in range(len(STEPS))]
        header = ["env_steps", "success_mean"] + [f"success_task{t}" for t in range(len(TASK_P))] + ["wall_s"]
        with open(os.path.join(d, "progress.csv"), "w") as f:
            f.write(",".join(header) + "\n")
            for k, s in enumerate(STEPS):
                vals = [str(s), repr(float(rows[k].mean()))] + [repr(float(x)) for x in rows[k]] + [str(k + 1.0)]
                f.write(",".join(vals) + "\n")
        open(os.path.join(d, "summary.json"), "w").write("{}\n")
        runs.append(rows)
    return np.array(runs)  # (runs x steps x tasks)


def stratified_bootstrap(scores, stat, reps, rng, stratified=True):
    n_run, n_task = scores.shape
    out = np.empty(reps)
    for b in range(reps):
        if stratified:
            idx = rng.integers(0, n_run, size=(n_run, n_task))
            sample = np.take_along_axis(scores, idx, axis=0)
        else:  # runs x tasks pooled and resampled as one set, ignoring the tasks
            flat = scores.reshape(-1)
            sample = flat[rng.integers(0, flat.size, size=flat.size)].reshape(n_run, n_task)
        out[b] = stat(sample)
    return np.percentile(out, 2.5), np.percentile(out, 97.5)


def dispersion_p_value(counts, n, reps, rng):
    """P(X^2 >= observed) for Binomial(n, pooled rate) counts: numpy's own parametric bootstrap."""
    def x2(c):
        p = c.sum(axis=-1, keepdims=True) / (n * c.shape[-1])
        with np.errstate(invalid="ignore", divide="ignore"):
            v = ((c - n * p) ** 2).sum(axis=-1) / (n * p * (1 - p)).squeeze(-1)
        return np.where((p.squeeze(-1) > 0) & (p.squeeze(-1) < 1), v, 0.0)
    observed = x2(np.asarray(counts, dtype=float))
    rate = np.sum(counts) / (n * len(counts))
    if rate <= 0 or rate >= 1:
        return 1.0
    sims = x2(rng.binomial(n, rate, size=(reps, len(counts))).astype(float))
    return (1 + np.sum(sims >= observed * (1 - 1e-12))) / (reps + 1)


failures = []


def check(name, ours, expected, tol=1e-9):
    if not abs(ours - expected) <= tol:
        failures.append(f"{name}: qmp report {ours!r}, expected {expected!r} (tolerance {tol})")


def main():
    qmp = sys.argv[1]
    rng = np.random.default_rng(12345)
    with tempfile.TemporaryDirectory() as root:
        runs = {"qmp": make_runs(root, "qmp", 7, rng, 0.05), "separated": make_runs(root, "separated", 9, rng, 0.0)}

        def report_of(*flags):
            """The env of `qmp report ROOT --format json FLAGS`, or None (the error printed)."""
            out = subprocess.run([qmp, "report", root, "--format", "json", *flags], capture_output=True, text=True)
            if out.returncode != 0:
                print(f"qmp report {' '.join(flags)} failed:", out.stderr)
                return None
            return json.loads(out.stdout)["envs"][0]
        subset = [3, 1]
        env = report_of("--reps", "20000")
        sub_env = report_of("--reps", "200", "--tasks", "3,1")
        win_env = report_of("--reps", "2000", "--window", "0.6")
        if env is None or sub_env is None or win_env is None:
            return 1
    if env["steps"] != STEPS or env["at_steps"] != STEPS[-1]:
        failures.append(f"steps {env['steps']} / at_steps {env['at_steps']}, expected {STEPS}")
    methods = {m["method"]: m for m in env["methods"]}
    iqm = lambda s: stats.trim_mean(s.reshape(-1), 0.25)  # noqa: E731
    mean = lambda s: s.mean(axis=0).mean()  # noqa: E731
    for name, r in runs.items():
        m = methods[name]
        final = r[:, -1, :]  # (runs x tasks)
        check(f"{name} IQM", m["final"]["iqm"]["estimate"], iqm(final))
        check(f"{name} mean", m["final"]["mean"]["estimate"], mean(final))
        check(f"{name} median", m["final"]["median"]["estimate"], np.median(final.mean(axis=0)))
        check(f"{name} optimality gap", m["final"]["optimality_gap"]["estimate"], 1 - np.minimum(final, 1).mean())
        for t in range(len(TASK_P)):
            check(f"{name} task {t}", m["per_task_final"][t]["estimate"], final[:, t].mean())
        for k in range(len(STEPS)):
            check(f"{name} IQM curve at {STEPS[k]}", m["curve"]["iqm"][k]["estimate"], iqm(r[:, k, :]))
        auc = normalised_auc(r)  # (runs x tasks)
        check(f"{name} AUC mean", m["auc"]["mean"]["estimate"], mean(auc))
        check(f"{name} AUC IQM", m["auc"]["iqm"]["estimate"], iqm(auc))
        for tau_i in (0, 25, 50, 99):
            tau = m["profile"]["tau"][tau_i]
            check(f"{name} profile at {tau}", m["profile"]["fraction"][tau_i], (final > tau).mean())
        # The bootstrap intervals against an independent stratified bootstrap.
        for stat_name, fn in (("mean", mean), ("iqm", iqm)):
            lo, hi = stratified_bootstrap(final, fn, 4000, np.random.default_rng(7))
            check(f"{name} {stat_name} CI lower bound vs numpy", m["final"][stat_name]["lo"], lo, tol=0.025)
            check(f"{name} {stat_name} CI upper bound vs numpy", m["final"][stat_name]["hi"], hi, tol=0.025)
        plo, phi = stratified_bootstrap(final, mean, 4000, np.random.default_rng(8), stratified=False)
        width, plain_width = m["final"]["mean"]["hi"] - m["final"]["mean"]["lo"], phi - plo
        if not width < 0.8 * plain_width:
            failures.append(f"{name}: stratified CI width {width:.3f} not clearly below the unstratified {plain_width:.3f}")

    def poi(x, y):
        return float(np.mean([stats.mannwhitneyu(x[:, t], y[:, t], alternative="two-sided").statistic / (len(x) * len(y))
                              for t in range(x.shape[1])]))
    auc = {k: normalised_auc(r) for k, r in runs.items()}
    found = [p for p in env["improvement"] if p["x"] == "qmp" and p["y"] == "separated"]
    if len(found) != 1:
        failures.append(f"expected one qmp > separated comparison, got {env['improvement']}")
    else:
        entry = found[0]
        check("P(qmp > separated)", entry["estimate"], poi(runs["qmp"][:, -1, :], runs["separated"][:, -1, :]))
        check("P(qmp > separated) of the AUC", entry["auc"]["estimate"], poi(auc["qmp"], auc["separated"]))
        if not entry["lo"] <= entry["estimate"] <= entry["hi"]:
            failures.append(f"P(X > Y) interval {entry} does not hold its estimate")

    # --tasks 3,1: every statistic over those columns, in that order.
    if sub_env["task_ids"] != subset or sub_env["n_task"] != 2 or sub_env["env_tasks"] != len(TASK_P):
        failures.append(f"--tasks 3,1: task_ids {sub_env['task_ids']}, n_task {sub_env['n_task']}")
    sub_methods = {m["method"]: m for m in sub_env["methods"]}
    for name, r in runs.items():
        m, final = sub_methods[name], r[:, -1, subset]
        check(f"--tasks {name} IQM", m["final"]["iqm"]["estimate"], iqm(final))
        check(f"--tasks {name} mean", m["final"]["mean"]["estimate"], mean(final))
        check(f"--tasks {name} AUC mean", m["auc"]["mean"]["estimate"], mean(normalised_auc(r)[:, subset]))
        check(f"--tasks {name} task 3", m["per_task_final"][0]["estimate"], final[:, 0].mean())
        if m["mixture"] is not None:
            failures.append(f"--tasks {name}: a mixture for a task subset")
    sub_poi = [p for p in sub_env["improvement"] if p["x"] == "qmp" and p["y"] == "separated"]
    if len(sub_poi) == 1:
        check("--tasks P(qmp > separated)", sub_poi[0]["estimate"],
              poi(runs["qmp"][:, -1, subset], runs["separated"][:, -1, subset]))
    else:
        failures.append(f"--tasks: expected one qmp > separated comparison, got {sub_env['improvement']}")
    # --window 0.6: the evaluations after 20k, each run's success averaged over them.
    window = slice(2, None)
    if win_env["window_steps"] != STEPS[window]:
        failures.append(f"--window 0.6: window_steps {win_env['window_steps']}, expected {STEPS[window]}")
    win_methods = {m["method"]: m for m in win_env["methods"]}
    drng = np.random.default_rng(99)
    far_below = 0
    for name, r in runs.items():
        m, scores = win_methods[name], r[:, window, :].mean(axis=1)  # (runs x tasks)
        check(f"--window {name} mean", m["window"]["aggregates"]["mean"]["estimate"], mean(scores))
        check(f"--window {name} IQM", m["window"]["aggregates"]["iqm"]["estimate"], iqm(scores))
        for t in range(len(TASK_P)):
            check(f"--window {name} task {t}", m["window"]["per_task"][t]["estimate"], scores[:, t].mean())
            counts = np.rint(r[:, window, t] * EPISODES).astype(int)  # (runs x evaluations)
            p = np.array([dispersion_p_value(c, EPISODES, 20000, drng) for c in counts])
            sure, maybe, ours = int(np.sum(p < 0.003)), int(np.sum(p <= 0.03)), m["window"]["changed"][t]
            far_below += sure
            if not (sure <= ours <= maybe) or m["window"]["tested"][t] != len(counts):
                failures.append(f"--window {name} task {t}: {ours} of {m['window']['tested'][t]} changed; numpy: "
                                f"{sure} far below the level, {maybe} at most 0.03 (p-values {np.round(p, 4).tolist()})")
    if far_below == 0:
        failures.append("--window: no run's policy change is far below the level: the count check has no teeth")
    win_poi = [p for p in win_env["improvement"] if p["x"] == "qmp" and p["y"] == "separated"]
    if len(win_poi) == 1 and win_poi[0]["window"] is not None:
        check("--window P(qmp > separated)", win_poi[0]["window"]["estimate"],
              poi(runs["qmp"][:, window, :].mean(axis=1), runs["separated"][:, window, :].mean(axis=1)))
    else:
        failures.append(f"--window: expected one qmp > separated comparison with a window, got {win_env['improvement']}")
    if failures:
        print("report_scipy_check: FAILED\n  " + "\n  ".join(failures))
        return 1
    print("report_scipy_check: OK (IQM, mean, median, optimality gap, per-task, AUC, profiles, P(X > Y) "
          "against scipy/numpy; CIs against a numpy stratified bootstrap; the same over --tasks 3,1; "
          "the window's statistics and policy-change counts)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
