#!/usr/bin/python3
"""Smoke test of tools/plot_report.py on a synthetic report.json (schema of `qmp report`).

Env "reacher": 3 tasks, methods "qmp" (with a mixture matrix and learner series whose first
point is null: no update before it) and "separated" (no "learner" key: an older report), 3 runs,
6 steps, one improvement entry, a null steps_to_threshold and null (NaN) interval bounds, and a
window (its aggregates drawn below the final ones).
Env "point": 1 method, 1 task, 1 run, 1 step (zero-width intervals), no improvement.
Checks that exactly the expected PNGs are written (valid signature, > 5 kB), and that a report
without "envs" fails with "missing key" and writes nothing, and that a learner lacking a series
fails naming it. Exits 0 on success.
"""
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.normpath(os.path.join(HERE, "..", "..", "tools", "plot_report.py"))
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
STATS = ("iqm", "mean", "median", "optimality_gap")


def iv(estimate, width=0.0):
    return {"estimate": estimate, "lo": max(0.0, estimate - width), "hi": min(1.0, estimate + width)}


def method(name, env, n_task, steps, n_runs, width, mixture=None):
    top = steps[-1]
    curve = [iv(0.9 * s / top, width) for s in steps]
    tau = [k / 20 for k in range(21)]
    fraction = [max(0.0, 1.0 - t) for t in tau]
    return {
        "method": name,
        "runs": [{"dir": f"runs/{env}/{name}/seed{s}", "seed": s, "env_steps": top, "wall_s": 10.0}
                 for s in range(n_runs)],
        "final": {k: iv(0.1 if k == "optimality_gap" else 0.9, width) for k in STATS},
        "auc": {k: iv(0.5, width) for k in STATS},
        "per_task_final": [iv(0.9, width) for _ in range(n_task)],
        "curve": {"iqm": curve, "mean": curve},
        "task_curves": [[iv(min(1.0, (0.5 + 0.2 * t) * s / top), width) for s in steps]
                        for t in range(n_task)],
        "steps_to_threshold": {"iqm": next((s for s, c in zip(steps, curve) if c["estimate"] >= 0.5), None),
                               "iqm_lower": None},
        "profile": {"tau": tau, "fraction": fraction,
                    "lo": [max(0.0, f - width) for f in fraction],
                    "hi": [min(1.0, f + width) for f in fraction]},
        "mixture": mixture,
    }


def report():
    steps = [10000 * (k + 1) for k in range(6)]
    qmp = method("qmp", "reacher", 3, steps, 3, 0.1,
                 mixture=[[0.8, 0.1, 0.1], [0.2, 0.7, 0.1], [0.05, 0.15, 0.8]])
    nan = {"estimate": None, "lo": None, "hi": None}
    qmp["learner"] = {"alpha": [nan] + [iv(1.0 / (k + 1), 0.05) for k in range(1, 6)],
                      "entropy": [nan] + [iv(1.0 - 0.4 * k, 0.1) for k in range(1, 6)],
                      "alpha_x_entropy": [nan] + [iv((1.0 - 0.4 * k) / (k + 1), 0.05) for k in range(1, 6)],
                      "qf1_values": [nan] + [iv(0.5 - 0.3 * k, 0.2) for k in range(1, 6)]}
    separated = method("separated", "reacher", 3, steps, 3, 0.1)
    separated["curve"]["iqm"][2] = {"estimate": 0.3, "lo": None, "hi": None}  # NaN bounds
    separated["steps_to_threshold"]["iqm"] = None
    separated["final"]["median"] = {"estimate": None, "lo": None, "hi": None}
    for m in (qmp, separated):  # the window's aggregates: a second row of interval panels
        m["window"] = {"aggregates": {k: iv(0.2 if k == "optimality_gap" else 0.8, 0.1) for k in STATS},
                       "per_task": [iv(0.8, 0.1) for _ in range(3)], "tested": [3, 3, 3], "changed": [0, 1, 3]}
    reacher = {"env": "reacher", "window_steps": steps[3:], "title": "reacher, authors' success rule", "n_task": 3, "at_steps": steps[-1], "steps": steps,
               "methods": [qmp, separated],
               "improvement": [{"x": "qmp", "y": "separated", "estimate": 0.7, "lo": 0.5, "hi": 0.9,
                                "window": iv(0.6, 0.2)}]}
    point = {"env": "point", "n_task": 1, "at_steps": 5000, "steps": [5000],
             "methods": [method("qmp", "point", 1, [5000], 1, 0.0)], "improvement": []}
    return {"generator": "qmp report", "confidence": 0.95, "reps": 1000, "seed": 0, "threshold": 0.5,
            "envs": [reacher, point]}


EXPECTED = {f"{kind}_reacher.png" for kind in ("curves", "curves_mean", "tasks", "profile", "improvement", "intervals")}
EXPECTED |= {"mixture_reacher_qmp.png", "learner_reacher.png"}
EXPECTED |= {f"{kind}_point.png" for kind in ("curves", "curves_mean", "tasks", "profile", "intervals")}


def run(path, out):
    return subprocess.run([sys.executable, SCRIPT, path, "--out", out],
                          capture_output=True, text=True, timeout=120)


def write_json(path, doc):
    with open(path, "w") as f:
        json.dump(doc, f)


def check_good(tmp, failures):
    path = os.path.join(tmp, "report.json")
    out = os.path.join(tmp, "figs")
    write_json(path, report())
    r = run(path, out)
    if r.returncode != 0:
        failures.append(f"exit {r.returncode} on a valid report: {r.stderr.strip()}")
        return
    found = set(os.listdir(out)) if os.path.isdir(out) else set()
    if found != EXPECTED:
        failures.append(f"files: missing {sorted(EXPECTED - found)}, unexpected {sorted(found - EXPECTED)}")
    printed = {os.path.basename(line) for line in r.stdout.split()}
    if printed != found:
        failures.append(f"stdout lists {sorted(printed)}, directory holds {sorted(found)}")
    for name in sorted(found & EXPECTED):
        with open(os.path.join(out, name), "rb") as f:
            data = f.read()
        if not data.startswith(PNG_SIGNATURE):
            failures.append(f"{name}: not a PNG")
        elif len(data) <= 5000:
            failures.append(f"{name}: only {len(data)} bytes")


def check_missing_envs(tmp, failures):
    path = os.path.join(tmp, "bad.json")
    out = os.path.join(tmp, "bad_figs")
    doc = report()
    del doc["envs"]
    write_json(path, doc)
    r = run(path, out)
    if r.returncode == 0:
        failures.append("a report without 'envs' exited 0")
    if "missing key" not in r.stderr:
        failures.append(f"no 'missing key' in stderr for a report without 'envs': {r.stderr.strip()!r}")
    if os.path.exists(out):
        failures.append(f"a report without 'envs' created {out}")


def check_bad_title(tmp, failures):
    path = os.path.join(tmp, "bad_title.json")
    doc = report()
    doc["envs"][0]["title"] = 5
    write_json(path, doc)
    r = run(path, os.path.join(tmp, "bad_title_figs"))
    if r.returncode == 0 or "envs[0] (reacher).title" not in r.stderr:
        failures.append(f"a numeric title: exit {r.returncode}, stderr {r.stderr.strip()!r}")


def check_bad_learner(tmp, failures):
    path = os.path.join(tmp, "bad_learner.json")
    doc = report()
    del doc["envs"][0]["methods"][0]["learner"]["entropy"]
    write_json(path, doc)
    r = run(path, os.path.join(tmp, "bad_learner_figs"))
    if r.returncode == 0 or "missing key 'entropy'" not in r.stderr or "(qmp).learner" not in r.stderr:
        failures.append(f"a learner without entropy: exit {r.returncode}, stderr {r.stderr.strip()!r}")


def main():
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        check_good(tmp, failures)
        check_missing_envs(tmp, failures)
        check_bad_title(tmp, failures)
        check_bad_learner(tmp, failures)
    for f in failures:
        print(f"plot_report_smoke: FAIL: {f}")
    if failures:
        return 1
    print(f"plot_report_smoke: OK ({len(EXPECTED)} figures)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
