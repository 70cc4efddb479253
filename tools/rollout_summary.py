#!/usr/bin/python3
"""One row per episode of a `qmp eval --record` CSV: its task, number, steps, return and success,
and for each --column its minimum, maximum and last value over the episode, as CSV on stdout.

  tools/rollout_summary.py steps.csv [--task T] [--column obs_5 ...] [--label NAME]

e.g. for Manipulation's drawer-open (task 2), the handle's y (obs_5) shows how far the drawer
opened (its rest is 0.73; the stop 0.57), the hand's (obs_0..obs_2) where the hand ended:
  tools/rollout_summary.py steps.csv --task 2 --column obs_5 --column obs_0 --column obs_1
--label adds a first column with NAME on every row, to stack several runs' summaries.
"""
import argparse
import csv
import signal
import sys


def summarise(path, task, columns):
    try:
        f = open(path, newline="")
    except OSError as e:
        sys.exit(f"rollout_summary: {path}: {e.strerror}")
    with f:
        rows = csv.DictReader(f)
        need = ["task", "episode", "step", "reward", "success"] + columns
        missing = [c for c in need if c not in (rows.fieldnames or [])]
        if missing:
            sys.exit(f"rollout_summary: {path}: not a `qmp eval --record` file with {', '.join(missing)} "
                     f"(its columns: {', '.join(rows.fieldnames or [])})")
        episodes = {}
        for line, r in enumerate(rows, start=2):
            try:
                key = (int(r["task"]), int(r["episode"]))
                step, reward, success = int(r["step"]), float(r["reward"]), int(r["success"])
                values = [float(r[c]) for c in columns]
            except (TypeError, ValueError) as e:
                sys.exit(f"rollout_summary: {path}:{line}: {e}")
            if task is not None and key[0] != task:
                continue
            e = episodes.get(key)
            if e is None:
                if step != 0:
                    sys.exit(f"rollout_summary: {path}:{line}: episode {key} starts at step {step}, not 0")
                e = episodes[key] = {"steps": 0, "return": 0.0, "success": 0,
                                     "min": list(values), "max": list(values), "last": list(values)}
            elif step != e["steps"]:
                sys.exit(f"rollout_summary: {path}:{line}: episode {key} jumps to step {step} after {e['steps'] - 1}")
            e["steps"] += 1
            e["return"] += reward
            e["success"] = max(e["success"], success)
            for k, v in enumerate(values):
                e["min"][k] = min(e["min"][k], v)
                e["max"][k] = max(e["max"][k], v)
                e["last"][k] = v
    return episodes


def main():
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends the output quietly
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("record", help="a CSV written by `qmp eval --record`")
    ap.add_argument("--task", type=int, help="only this task's episodes")
    ap.add_argument("--column", action="append", default=[], help="a column to summarise (repeatable)")
    ap.add_argument("--label", help="a first column with this value on every row")
    a = ap.parse_args()
    episodes = summarise(a.record, a.task, a.column)
    out = csv.writer(sys.stdout, lineterminator="\n")
    head = ["task", "episode", "steps", "return", "success"]
    for c in a.column:
        head += [f"{c}_min", f"{c}_max", f"{c}_last"]
    out.writerow((["label"] if a.label else []) + head)
    for (task, episode), e in sorted(episodes.items()):
        row = [task, episode, e["steps"], f"{e['return']:.6g}", e["success"]]
        for k in range(len(a.column)):
            row += [f"{e['min'][k]:.6g}", f"{e['max'][k]:.6g}", f"{e['last'][k]:.6g}"]
        out.writerow(([a.label] if a.label else []) + row)


if __name__ == "__main__":
    main()
