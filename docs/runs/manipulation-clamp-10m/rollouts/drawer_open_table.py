#!/usr/bin/python3
"""The drawer-open table of docs/RESULTS.md ("What drawer-open's policies do when they fail") from
this directory's files: drawer_open_episodes.csv (tools/rollout_summary.py of each final
checkpoint's `qmp eval --record`, 20 episodes per task, seed 7) and the eval JSONs beside it.

How far an episode opened the drawer is 0.73 - min(obs_5) (the handle's y at rest is 0.73; the
stop is at 0.57); its success under a looser rule is recomputed from that depth (the handle's x
and z equal the goal's throughout, so the success error is the handle's y - 0.54) and checked
against the env's own rule in the eval-*-within*.json files (success_epsilon set to 5 mm, 2 cm).
"""
import collections
import csv
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REST_Y, GOAL_Y, TOLERANCE = 0.73, 0.54, 0.03


def successes(path):
    return json.load(open(path))["tasks"][2]["successes"]


def main():
    rows = list(csv.DictReader(open(os.path.join(HERE, "drawer_open_episodes.csv"))))
    print("| final checkpoint, 20 drawer-open episodes | successes | failures: never hooked (opened < 2 cm) "
          "| partly opened (2-14 cm) | pulled to 14-15.9 cm, short of the stop | successes within 5 mm "
          "| within 2 cm | median return: successes, failures |")
    print("|---|---|---|---|---|---|---|---|")
    totals = collections.defaultdict(collections.Counter)
    for label in dict.fromkeys(r["label"] for r in rows):
        method, seed = label.split("/")
        c = collections.Counter()
        returns = {True: [], False: []}
        for r in rows:
            if r["label"] != label:
                continue
            depth = REST_Y - float(r["obs_5_min"])
            ok = r["success"] == "1"
            returns[ok].append(float(r["return"]))
            c["ok"] += ok
            if not ok:
                c["none" if depth < 0.02 else "part" if depth < 0.14 else "near"] += 1
            for eps in (0.005, 0.02):
                c[eps] += float(r["obs_5_min"]) - GOAL_Y <= TOLERANCE + eps + 1e-6
        for eps in (0.005, 0.02):
            env_rule = successes(os.path.join(HERE, f"eval-{method}-{seed}-within{eps}.json"))
            if env_rule != c[eps]:
                sys.exit(f"drawer_open_table: {label} within {eps}: {c[eps]} from the depths, {env_rule} by the env's rule")
        if successes(os.path.join(HERE, f"eval-{method}-{seed}.json")) != c["ok"]:
            sys.exit(f"drawer_open_table: {label}: the record and its eval JSON disagree")
        med = {k: sorted(v)[len(v) // 2] if v else None for k, v in returns.items()}
        fmt = lambda x: "-" if x is None else f"{x:.0f}"
        print(f"| {method} {seed} | {c['ok']} | {c['none']} | {c['part']} | {c['near']} | {c[0.005]} | {c[0.02]} "
              f"| {fmt(med[True])}, {fmt(med[False])} |")
        totals[method].update(c)
    for method, c in totals.items():
        print(f"| {method}, all 100 | {c['ok']} | {c['none']} | {c['part']} | {c['near']} | {c[0.005]} | {c[0.02]} | |")


if __name__ == "__main__":
    main()
