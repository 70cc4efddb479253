#!/usr/bin/python3
"""Plots from qmp run directories (Debian's python3-matplotlib, no other dependency).

  tools/plot_runs.py RUNS... [--out DIR]

RUNS are run directories (holding progress.csv) or directories below which they live. Runs are
grouped by (env, method) from each run's config.toml. Writes into --out (default: the first
RUNS argument):
  curves_<env>.png         success vs env steps, mean and 95% t-interval over seeds per method
                           (the paper's Figure 4)
  tasks_<env>_<method>.png per-task success curves, mean over seeds
  mixture_<env>_<method>.png  the T x T matrix "share of task i's data chosen from pi_j",
                           averaged over training and seeds (the paper's Figure 5), for the
                           mixture methods
"""
import argparse
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228]


def t95(dof):
    if dof < 1:
        return 0.0
    return T95[dof - 1] if dof <= len(T95) else 1.96 + 2.4 / dof


def config_value(path, section, key):
    cur = None
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line.startswith("["):
                cur = line[1:line.index("]")]
            elif cur == section and line.startswith(key + " ="):
                return line.split("=", 1)[1].strip().strip("\"'")
    return ""


def find_runs(paths):
    runs = []
    for p in paths:
        if not os.path.isdir(p):
            sys.exit(f"plot_runs.py: {p}: no such directory")
        for root, _dirs, files in os.walk(p):
            if "progress.csv" in files and "config.toml" in files:
                cfg = os.path.join(root, "config.toml")
                with open(os.path.join(root, "progress.csv")) as f:
                    rows = list(csv.DictReader(f))
                if rows:
                    runs.append({
                        "dir": root,
                        "env": config_value(cfg, "env", "name"),
                        "method": config_value(cfg, "train", "method"),
                        "rows": rows,
                    })
    if not runs:
        sys.exit("plot_runs.py: no run directories (progress.csv + config.toml) found")
    return runs


def mean_ci(values):
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, 0.0
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    return m, t95(n - 1) * sd / math.sqrt(n)


def aligned(runs, column):
    """Steps common to all runs of a group and, per step, the values of every run."""
    n = min(len(r["rows"]) for r in runs)
    steps = [float(runs[0]["rows"][k]["env_steps"]) for k in range(n)]
    vals = [[float(r["rows"][k][column]) for r in runs] for k in range(n)]
    return steps, vals


def label_success_axes(ax, ylabel, title, legend_size, ncol=1):
    """Axes of a success-rate curve plot: env steps against a rate in [0, 1]."""
    ax.set_xlabel("env steps (all tasks)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.legend(fontsize=legend_size, ncol=ncol)
    ax.grid(alpha=0.3)


def save(fig, path, written):
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out = a.out or a.runs[0]
    os.makedirs(out, exist_ok=True)
    groups = {}
    for r in find_runs(a.runs):
        groups.setdefault((r["env"], r["method"]), []).append(r)
    written = []
    for env in sorted({e for e, _ in groups}):
        fig, ax = plt.subplots(figsize=(6, 4))
        for (e, method), rs in sorted(groups.items()):
            if e != env:
                continue
            steps, vals = aligned(rs, "success_mean")
            stats = [mean_ci(v) for v in vals]
            m = [s[0] for s in stats]
            lo = [max(0.0, s[0] - s[1]) for s in stats]
            hi = [min(1.0, s[0] + s[1]) for s in stats]
            (line,) = ax.plot(steps, m, label=f"{method} ({len(rs)} seeds)")
            ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.2)
        label_success_axes(ax, "success rate (mean over tasks)", f"{env}: mean and 95% interval over seeds", 8)
        save(fig, os.path.join(out, f"curves_{env}.png"), written)
    for (env, method), rs in sorted(groups.items()):
        header = rs[0]["rows"][0].keys()
        tasks = sorted(int(k[len("success_task"):]) for k in header if k.startswith("success_task"))
        fig, ax = plt.subplots(figsize=(6, 4))
        for t in tasks:
            steps, vals = aligned(rs, f"success_task{t}")
            ax.plot(steps, [sum(v) / len(v) for v in vals], label=f"task {t}")
        label_success_axes(ax, "success rate", f"{env} / {method}: per task, mean over {len(rs)} seeds", 7, ncol=2)
        save(fig, os.path.join(out, f"tasks_{env}_{method}.png"), written)
        if "mix_0_0" in header:
            T = len(tasks)
            mat = [[0.0] * T for _ in range(T)]
            count = 0
            for r in rs:
                for row in r["rows"]:
                    count += 1
                    for i in range(T):
                        for j in range(T):
                            mat[i][j] += float(row[f"mix_{i}_{j}"])
            mat = [[v / count for v in row] for row in mat]
            fig, ax = plt.subplots(figsize=(1.0 + 0.55 * T, 0.8 + 0.5 * T))
            im = ax.imshow(mat, cmap="viridis", vmin=0.0, vmax=max(max(r) for r in mat))
            for i in range(T):
                for j in range(T):
                    ax.text(j, i, f"{mat[i][j]:.2f}", ha="center", va="center", fontsize=7,
                            color="white" if mat[i][j] < 0.5 * im.get_clim()[1] else "black")
            ax.set_xlabel("policy j that acted")
            ax.set_ylabel("task i (whose data)")
            ax.set_xticks(range(T))
            ax.set_yticks(range(T))
            ax.set_title(f"{env} / {method}: share of task i's data from pi_j", fontsize=9)
            fig.colorbar(im, ax=ax, fraction=0.046)
            save(fig, os.path.join(out, f"mixture_{env}_{method}.png"), written)
    for p in written:
        print(p)


if __name__ == "__main__":
    main()
