#!/usr/bin/python3
"""Figures from a `qmp report` JSON (rliable statistics; Debian's python3-matplotlib and numpy).

  tools/plot_report.py REPORT_JSON --out DIR

Writes into DIR (created if missing), for every env of the report:
  curves_<env>.png             IQM success vs env steps per method, CI as a band (paper's Figure 4)
  curves_mean_<env>.png        the same for the mean, which still moves while most (run, task)
                               scores are 0 and the IQM is flat there
  tasks_<env>.png              one panel per task: mean success vs env steps per method (Figure 7)
  mixture_<env>_<method>.png   heatmap "share of task i's data chosen from policy j" (Figure 5),
                               for each method whose mixture is not null
  profile_<env>.png            performance profile: fraction of runs with score > tau
  improvement_<env>.png        probability of improvement P(X > Y) of the final success and of
                               the AUC (skipped if there is none)
  intervals_<env>.png          Median / IQM / Mean / Optimality gap interval estimates
  learner_<env>.png            the learner's alpha, entropy, alpha x entropy (the soft target's
                               bonus per step) and mean Q1 vs env steps, for the methods whose
                               "learner" is not null (skipped if none has it)

The whole report is checked before anything is written; a malformed report exits 1 with
"plot_report.py: error: FILE: what is wrong". Null numbers are read as NaN and not drawn.
"""
import argparse
import json
import math
import os
import re
import sys
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

PROG = "plot_report.py"
# The "learner" series of a method, as qmp report names them, with each panel's label.
LEARNER_PANELS = [("alpha", "entropy coefficient alpha"), ("entropy", "entropy (-log pi)"),
                  ("alpha_x_entropy", "alpha x entropy (bonus per step)"), ("qf1_values", "mean Q1")]
FINAL_PANELS = [("median", "Median", "success"), ("iqm", "IQM", "success"),
                ("mean", "Mean", "success"),
                ("optimality_gap", "Optimality gap", "optimality gap (lower is better)")]


class ReportError(Exception):
    pass


# ---------------------------------------------------------------------------------------------
# Reading and checking the report


def field(obj, key, where):
    if not isinstance(obj, dict):
        raise ReportError(f"{where or 'top level'}: expected an object")
    if key not in obj:
        raise ReportError(f"missing key '{key}'" + (f" in {where}" if where else ""))
    return obj[key]


def as_list(value, where, length=None):
    if not isinstance(value, list):
        raise ReportError(f"{where}: expected a list")
    if length is not None and len(value) != length:
        raise ReportError(f"{where}: expected {length} entries, found {len(value)}")
    return value


def number(value, where):
    """A float; null becomes NaN."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ReportError(f"{where}: expected a number, found {json.dumps(value)}")
    return float(value)


def numbers(value, where, length=None):
    return np.array([number(v, f"{where}[{k}]") for k, v in enumerate(as_list(value, where, length))])


def interval(obj, where):
    """(estimate, lo, hi) as floats."""
    return tuple(number(field(obj, k, where), f"{where}.{k}") for k in ("estimate", "lo", "hi"))


def intervals(value, where, length):
    """An (n, 3) array of (estimate, lo, hi) rows."""
    rows = [interval(v, f"{where}[{k}]") for k, v in enumerate(as_list(value, where, length))]
    return np.array(rows, dtype=float).reshape(len(rows), 3)


@dataclass
class Method:
    name: str
    n_runs: int
    final: dict                 # statistic -> (estimate, lo, hi)
    curve: np.ndarray           # (n_steps, 3): IQM over runs
    mean_curve: np.ndarray      # (n_steps, 3): mean over runs
    task_curves: np.ndarray     # (n_task, n_steps, 3): mean over runs
    tau: np.ndarray
    profile: np.ndarray         # (n_tau, 3): fraction, lo, hi
    mixture: np.ndarray = None  # (n_task, n_task) or None
    learner: dict = None        # LEARNER_PANELS key -> (n_steps, 3), or None
    to_threshold: float = None  # first step at which the IQM reaches the threshold, or None
    window: dict = None         # statistic -> (estimate, lo, hi) over the report's window, or None
    color: tuple = None


@dataclass
class Improvement:
    x: str
    y: str
    iv: tuple              # P(X > Y) of the success at the report point
    auc_iv: tuple = None   # P(X > Y) of the area under the curve, when the report has it
    window_iv: tuple = None  # P(X > Y) of the success averaged over the window, when the report has one


@dataclass
class Env:
    name: str
    n_task: int
    task_ids: list         # the env's index of each reported task (a subset under --tasks)
    title: str             # qmp report's: the name, the task subset, the score when not the env's
    at_steps: float
    steps: np.ndarray
    methods: list
    improvement: list
    window_steps: list = None  # the evaluations of the report's window, or None


def name_of(obj, key, where):
    name = field(obj, key, where)
    if not isinstance(name, str) or not name:
        raise ReportError(f"{where}.{key}: expected a non-empty string")
    return name


def read_profile(prof, where):
    """tau and an (n_tau, 3) array of (fraction, lo, hi)."""
    tau = numbers(field(prof, "tau", where), f"{where}.tau")
    cols = [numbers(field(prof, key, where), f"{where}.{key}", len(tau)) for key in ("fraction", "lo", "hi")]
    return tau, np.stack(cols, axis=1).reshape(len(tau), 3)


def read_mixture(value, where, n_task):
    if value is None:
        return None
    rows = as_list(value, where, n_task)
    return np.array([numbers(r, f"{where}[{i}]", n_task) for i, r in enumerate(rows)]).reshape(n_task, n_task)


def read_learner(value, where, n_steps):
    if value is None:
        return None
    return {key: intervals(field(value, key, where), f"{where}.{key}", n_steps) for key, _ in LEARNER_PANELS}


def read_method(m, where, n_task, n_steps):
    where = f"{where} ({name_of(m, 'method', where)})"
    final = field(m, "final", where)
    tasks = as_list(field(m, "task_curves", where), f"{where}.task_curves", n_task)
    tau, profile = read_profile(field(m, "profile", where), f"{where}.profile")
    stt = m.get("steps_to_threshold")  # optional: only annotates the curves
    stt = stt.get("iqm") if isinstance(stt, dict) else None
    return Method(
        name=m["method"],
        n_runs=len(as_list(field(m, "runs", where), f"{where}.runs")),
        final={key: interval(field(final, key, f"{where}.final"), f"{where}.final.{key}")
               for key, _, _ in FINAL_PANELS},
        curve=intervals(field(field(m, "curve", where), "iqm", f"{where}.curve"), f"{where}.curve.iqm", n_steps),
        mean_curve=intervals(field(field(m, "curve", where), "mean", f"{where}.curve"), f"{where}.curve.mean",
                             n_steps),
        task_curves=np.array([intervals(t, f"{where}.task_curves[{i}]", n_steps)
                              for i, t in enumerate(tasks)]).reshape(n_task, n_steps, 3),
        tau=tau, profile=profile,
        mixture=read_mixture(field(m, "mixture", where), f"{where}.mixture", n_task),
        learner=read_learner(m.get("learner"), f"{where}.learner", n_steps),  # optional: newer reports
        to_threshold=None if stt is None else number(stt, f"{where}.steps_to_threshold.iqm"),
        window=read_window(m.get("window"), f"{where}.window"))  # optional: reports before 2026-12-25 lack it


def read_window(value, where):
    """The window's aggregates, or None when the report has none (no window, or an older report)."""
    aggregates = value.get("aggregates") if isinstance(value, dict) else None
    if aggregates is None:
        return None
    return {key: interval(field(aggregates, key, f"{where}.aggregates"), f"{where}.aggregates.{key}")
            for key, _, _ in FINAL_PANELS}


def read_env(e, k):
    name = name_of(e, "env", f"envs[{k}]")
    where = f"envs[{k}] ({name})"
    n_task = field(e, "n_task", where)
    if isinstance(n_task, bool) or not isinstance(n_task, int) or n_task < 1:
        raise ReportError(f"{where}.n_task: expected a positive integer")
    task_ids = e.get("task_ids", list(range(n_task)))  # optional: reports before --tasks lack it
    if (not isinstance(task_ids, list) or len(task_ids) != n_task
            or any(isinstance(t, bool) or not isinstance(t, int) or t < 0 for t in task_ids)):
        raise ReportError(f"{where}.task_ids: expected {n_task} task indices")
    env_tasks = e.get("env_tasks", n_task)
    if isinstance(env_tasks, bool) or not isinstance(env_tasks, int) or env_tasks < n_task:
        raise ReportError(f"{where}.env_tasks: expected an integer of at least n_task ({n_task})")
    title = e.get("title", name)  # qmp report's: the task subset and the score it was read with
    if not isinstance(title, str) or not title:
        raise ReportError(f"{where}.title: expected a non-empty string")
    steps = numbers(field(e, "steps", where), f"{where}.steps")
    if len(steps) == 0:
        raise ReportError(f"{where}.steps: is empty")
    methods = [read_method(m, f"{where}.methods[{j}]", n_task, len(steps))
               for j, m in enumerate(as_list(field(e, "methods", where), f"{where}.methods"))]
    if not methods:
        raise ReportError(f"{where}.methods: is empty")
    for j, m in enumerate(methods):  # one colour per method for all figures of the env
        m.color = plt.get_cmap("tab10")(j % 10)
    improvement = []
    for j, d in enumerate(as_list(field(e, "improvement", where), f"{where}.improvement")):
        w = f"{where}.improvement[{j}]"
        auc = interval(d["auc"], f"{w}.auc") if "auc" in d else None
        window = interval(d["window"], f"{w}.window") if d.get("window") is not None else None
        improvement.append(Improvement(str(field(d, "x", w)), str(field(d, "y", w)), interval(d, w), auc, window))
    return Env(name=name, n_task=n_task, task_ids=task_ids, title=title, at_steps=number(field(e, "at_steps", where), f"{where}.at_steps"),
               steps=steps, methods=methods, improvement=improvement,
               window_steps=list(numbers(e["window_steps"], f"{where}.window_steps")) if e.get("window_steps") else None)


def load_report(path):
    try:
        with open(path) as f:
            doc = json.load(f)
    except OSError as e:
        raise ReportError(f"cannot read: {e.strerror}")
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ReportError(f"not valid JSON: {e}")
    envs = [read_env(e, k) for k, e in enumerate(as_list(field(doc, "envs", ""), "envs"))]
    if not envs:
        raise ReportError("envs: is empty, nothing to plot")
    confidence = number(doc.get("confidence", 0.95), "confidence")
    threshold = number(doc.get("threshold", 0.5), "threshold")
    return envs, confidence, threshold


# ---------------------------------------------------------------------------------------------
# Drawing helpers


def fmt_steps(v, _pos=None):
    if not math.isfinite(v):
        return "?"
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(v) >= scale:
            return f"{v / scale:.4g}{suffix}"
    return f"{v:g}"


def plural(n, word):
    return f"{n} {word}" + ("" if n == 1 or n == "1" else "s")


def runs_text(methods):
    counts = sorted({m.n_runs for m in methods})
    return plural(counts[0] if len(counts) == 1 else f"{counts[0]}-{counts[-1]}", "run")


def band_line(ax, x, iv, color, label=None, step=False):
    """Estimate as a line with its [lo, hi] band; a marker with an error bar for a single x."""
    est, lo, hi = iv[:, 0], iv[:, 1], iv[:, 2]
    if len(x) == 1:
        yerr = np.nan_to_num(np.abs([est - lo, hi - est]), nan=0.0)
        ax.errorbar(x, est, yerr=yerr, fmt="o", color=color, capsize=5, markersize=6, label=label)
        return
    where = "post" if step else None
    ax.fill_between(x, lo, hi, color=color, alpha=0.2, linewidth=0, step=where)
    if step:
        ax.step(x, est, where="post", color=color, label=label)
    else:
        ax.plot(x, est, color=color, label=label)


def success_axes(ax, steps, xlabel=True):
    """Axes of a success curve: env steps (k/M formatted) against a rate in [0, 1]."""
    ax.set_ylim(-0.03, 1.03)
    ax.xaxis.set_major_formatter(FuncFormatter(fmt_steps))
    if len(steps) == 1:
        ax.set_xlim(steps[0] * 0.5, steps[0] * 1.5 if steps[0] > 0 else 1.0)
        ax.set_xticks(steps)
    if xlabel:
        ax.set_xlabel("env steps (all tasks)")
    ax.grid(alpha=0.3)


def legend_below(ax):
    """The axes' legend under its x label, so that it never covers data."""
    n = len(ax.get_legend_handles_labels()[1])
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=min(n, 2), frameon=False, fontsize=9)


def figure_legend_below(fig, ax, ncol):
    """One legend for a grid of panels (ax's entries), in rows of ncol under them."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), ncol), frameon=False)
    legend_h = 0.3 * math.ceil(len(labels) / ncol)
    fig.tight_layout(rect=(0, legend_h / fig.get_figheight(), 1, 1))


def interval_rows(ax, y, ivs, colors, lw):
    """Horizontal CI bars at heights y with a thin vertical tick at each estimate; NaN skipped."""
    for yy, (est, lo, hi), c in zip(y, ivs, colors):
        if math.isfinite(lo) and math.isfinite(hi):
            ax.hlines(yy, lo, hi, color=c, linewidth=lw, alpha=0.75)
            if hi - lo <= 1e-9:  # zero width (e.g. a single run): keep the colour visible
                ax.plot([lo], [yy], marker="s", markersize=lw, color=c, alpha=0.75)
        if math.isfinite(est):
            ax.vlines(est, yy - 0.3, yy + 0.3, color="black", linewidth=1.5)


def save(fig, out, name):
    path = os.path.join(out, name)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(path)


def safe_name(s):
    return re.sub(r"[^A-Za-z0-9._-]+", "_", s)


# ---------------------------------------------------------------------------------------------
# Figures


def plot_curves(env, conf, label, curve_of, threshold=None):
    """One statistic's curve per method (curve_of(m): (n_steps, 3)); with a threshold, its line
    and where each method first reaches it (m.to_threshold, the IQM's)."""
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    if threshold is not None:
        ax.axhline(threshold, color="grey", linestyle=":", linewidth=1)
    for m in env.methods:
        text = f"{m.name} ({plural(m.n_runs, 'run')}"
        if threshold is not None:
            reach = (f"at {fmt_steps(m.to_threshold)}" if m.to_threshold is not None else "never")
            text += f"; {label} ≥ {threshold:g} {reach}"
        band_line(ax, env.steps, curve_of(m), m.color, text + ")")
        if threshold is not None and m.to_threshold is not None:
            ax.plot([m.to_threshold], [threshold], marker="v", color=m.color, markersize=8, linestyle="none")
    success_axes(ax, env.steps)
    ax.set_ylabel(f"{label} success")
    fig.suptitle(f"{env.title}: {label} success ({conf}% stratified-bootstrap CI, {runs_text(env.methods)})")
    legend_below(ax)
    return fig


def plot_tasks(env, conf):
    ncol = min(5, env.n_task)
    nrow = math.ceil(env.n_task / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(1.0 + 3.0 * ncol, 1.2 + 2.6 * nrow),
                             sharex=True, sharey=True, squeeze=False)
    for t, ax in enumerate(axes.flat):
        if t >= env.n_task:
            ax.set_visible(False)
            continue
        for m in env.methods:
            band_line(ax, env.steps, m.task_curves[t], m.color, m.name)
        success_axes(ax, env.steps, xlabel=t + ncol >= env.n_task)
        ax.xaxis.set_tick_params(labelbottom=t + ncol >= env.n_task)
        ax.set_title(f"task {env.task_ids[t]}")
        if t % ncol == 0:
            ax.set_ylabel("success (mean)")
    fig.suptitle(f"{env.title}: per-task mean success ({conf}% CI, {runs_text(env.methods)})")
    figure_legend_below(fig, axes.flat[0], 6)
    return fig


def plot_mixture(env, m):
    n = env.n_task
    cell = min(0.75, max(0.3, 9.0 / n))
    fig, ax = plt.subplots(figsize=(max(4.8, 2.2 + cell * n), max(3.6, 1.6 + cell * n)),
                           constrained_layout=True)
    im = ax.imshow(m.mixture, cmap="viridis", vmin=0.0, vmax=1.0)
    size = min(10, max(5, 13 * cell))
    for i in range(n):
        for j in range(n):
            v = m.mixture[i, j]
            dark = not math.isfinite(v) or v < 0.6
            ax.text(j, i, f"{v:.2f}" if math.isfinite(v) else "n/a", ha="center", va="center",
                    fontsize=size, color="white" if dark else "black")
    ax.set_xticks(range(n))
    ax.set_yticks(range(n))
    ax.set_xlabel("policy chosen (j)")
    ax.set_ylabel("task (i)")
    ax.set_title(f"{env.title} / {m.name}:\nshare of task i's data from policy j", fontsize=10)
    fig.colorbar(im, ax=ax, shrink=0.9)
    return fig


def plot_profile(env, conf):
    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    for m in env.methods:
        band_line(ax, m.tau, m.profile, m.color, m.name, step=True)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("success threshold tau")
    ax.set_ylabel("fraction of runs with score > tau")
    fig.suptitle(f"{env.title}: performance profile at {fmt_steps(env.at_steps)} steps "
                 f"({conf}% CI, {runs_text(env.methods)})")
    ax.grid(alpha=0.3)
    legend_below(ax)
    return fig


def plot_improvement(env, conf):
    colors = {m.name: m.color for m in env.methods}
    rows = []  # (label, interval, colour): the success row of each pair, then its AUC and window rows
    for d in env.improvement:
        rows.append((f"P({d.x} > {d.y}), success", d.iv, colors.get(d.x, "grey")))
        if d.auc_iv is not None:
            rows.append((f"P({d.x} > {d.y}), AUC", d.auc_iv, colors.get(d.x, "grey")))
        if d.window_iv is not None:
            rows.append((f"P({d.x} > {d.y}), window mean", d.window_iv, colors.get(d.x, "grey")))
    n = len(rows)
    fig, ax = plt.subplots(figsize=(7.5, 1.5 + 0.55 * n), constrained_layout=True)
    y = np.arange(n)
    interval_rows(ax, y, [r[1] for r in rows], [r[2] for r in rows], lw=10)
    ax.axvline(0.5, color="grey", linestyle="--", linewidth=1)
    ax.set_yticks(y)
    ax.set_yticklabels([r[0] for r in rows])
    ax.set_ylim(n - 0.5, -0.5)
    ax.set_xlim(0, 1)
    ax.set_xlabel("probability of improvement")
    fig.suptitle(f"{env.title}: probability of improvement at {fmt_steps(env.at_steps)} steps ({conf}% CI)")
    ax.grid(axis="x", alpha=0.3)
    return fig


def plot_intervals(env, conf):
    """The aggregates at the report point; below them, when the report has a window, the same of
    each run's success averaged over the window's evaluations."""
    n = len(env.methods)
    rows = [("final", f"at {fmt_steps(env.at_steps)}")]
    if env.window_steps and all(m.window is not None for m in env.methods):
        rows.append(("window", f"{fmt_steps(env.window_steps[0])}-{fmt_steps(env.window_steps[-1])} mean"))
    fig, axes = plt.subplots(len(rows), len(FINAL_PANELS), figsize=(12, len(rows) * (1.6 + 0.5 * n)), sharey=True,
                             squeeze=False, constrained_layout=True)
    y = np.arange(n)
    for r, (attr, label) in enumerate(rows):
        for ax, (key, title, xlabel) in zip(axes[r], FINAL_PANELS):
            interval_rows(ax, y, [getattr(m, attr)[key] for m in env.methods], [m.color for m in env.methods], lw=12)
            ax.set_title(f"{title}, {label}" if len(rows) > 1 else title)
            ax.set_xlabel(xlabel)
            ax.margins(x=0.15)
            ax.grid(axis="x", alpha=0.3)
            ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
        axes[r][0].set_yticks(y)
        axes[r][0].set_yticklabels([m.name for m in env.methods])
        axes[r][0].set_ylim(n - 0.5, -0.5)
    fig.suptitle(f"{env.title}: final scores at {fmt_steps(env.at_steps)} steps "
                 f"({conf}% stratified-bootstrap CI, {runs_text(env.methods)})")
    return fig


def plot_learner(env, conf):
    """One panel per learner series; a NaN point (no update before that evaluation) is a gap."""
    methods = [m for m in env.methods if m.learner is not None]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True, squeeze=False)
    for ax, (key, label) in zip(axes.flat, LEARNER_PANELS):
        for m in methods:
            band_line(ax, env.steps, m.learner[key], m.color, m.name)
        if key == "alpha":
            est = np.concatenate([m.learner[key][:, 0] for m in methods])
            est = est[np.isfinite(est)]
            if len(est) and np.all(est > 0):  # alpha = exp(log alpha): a log axis shows its decay
                ax.set_yscale("log")
        else:
            ax.axhline(0.0, color="grey", linestyle=":", linewidth=1)
        ax.xaxis.set_major_formatter(FuncFormatter(fmt_steps))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("env steps (all tasks)")
    fig.suptitle(f"{env.title}: the learner, means over tasks and runs ({conf}% CI, {runs_text(methods)})")
    figure_legend_below(fig, axes.flat[0], 4)
    return fig


def plot_env(env, out, conf, threshold):
    name = safe_name(env.name)
    save(plot_curves(env, conf, "IQM", lambda m: m.curve, threshold), out, f"curves_{name}.png")
    save(plot_curves(env, conf, "mean", lambda m: m.mean_curve), out, f"curves_mean_{name}.png")
    save(plot_tasks(env, conf), out, f"tasks_{name}.png")
    for m in env.methods:
        if m.mixture is not None:
            save(plot_mixture(env, m), out, f"mixture_{name}_{safe_name(m.name)}.png")
    save(plot_profile(env, conf), out, f"profile_{name}.png")
    if env.improvement:
        save(plot_improvement(env, conf), out, f"improvement_{name}.png")
    save(plot_intervals(env, conf), out, f"intervals_{name}.png")
    if any(m.learner is not None for m in env.methods):
        save(plot_learner(env, conf), out, f"learner_{name}.png")


def main():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("report", metavar="REPORT_JSON")
    ap.add_argument("--out", required=True, metavar="DIR")
    a = ap.parse_args()
    try:
        envs, confidence, threshold = load_report(a.report)
    except ReportError as e:
        sys.exit(f"{PROG}: error: {a.report}: {e}")
    conf = f"{100 * confidence:g}"
    try:
        os.makedirs(a.out, exist_ok=True)
    except OSError as e:
        sys.exit(f"{PROG}: error: {a.out}: cannot create directory: {e.strerror}")
    for env in envs:
        plot_env(env, a.out, conf, threshold)


if __name__ == "__main__":
    main()
