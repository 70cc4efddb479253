#!/usr/bin/python3
"""Turns Google Benchmark JSON (run with --benchmark_repetitions) into a markdown table of
medians, plus ratios between benchmarks measured in the same run.

  bench/qmp_bench_kernels --benchmark_repetitions=5 --benchmark_out=k.json --benchmark_out_format=json
  tools/bench_table.py k.json [--filter REGEX] [--ratio FAST_REGEX SLOW_REGEX COUNTER]...

A ratio divides SLOW's median time by FAST's (or, with COUNTER, FAST's counter by SLOW's).
"""
import argparse
import json
import re
import statistics
import sys


def load(path):
    try:
        with open(path) as f:
            doc = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"bench_table: cannot read {path}: {e}")
    runs = {}
    for b in doc.get("benchmarks", []):
        if b.get("run_type") == "aggregate":
            continue
        runs.setdefault(b["run_name"], []).append(b)
    return doc.get("context", {}), runs


def median(rows, key):
    vals = [r[key] for r in rows if key in r]
    return statistics.median(vals) if vals else None


def fmt(x):
    if x is None:
        return ""
    if abs(x) >= 1e6:
        return f"{x / 1e6:.2f}M"
    if abs(x) >= 1e4:
        return f"{x / 1e3:.1f}k"
    return f"{x:.3g}" if abs(x) < 100 else f"{x:.0f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json")
    ap.add_argument("--filter", default=".")
    ap.add_argument("--counters", default="GFLOP,peak_pct,steps/s,nets/s,items_per_second")
    ap.add_argument("--ratio", nargs=3, action="append", default=[], metavar=("FAST", "SLOW", "COUNTER"),
                    help="COUNTER 'time' compares median real times")
    args = ap.parse_args()
    ctx, runs = load(args.json)
    counters = [c for c in args.counters.split(",") if c]
    print(f"Machine context: {ctx.get('num_cpus', '?')} CPUs at {ctx.get('mhz_per_cpu', '?')} MHz, "
          f"simd {ctx.get('simd_isa', '?')}, FMA peak {float(ctx.get('fma_peak_1t_gflops', 'nan')):.0f} GFLOP/s "
          f"(1 thread), {float(ctx.get('fma_peak_2t_gflops', 'nan')):.0f} (2 threads); "
          f"repetitions per row: {max((len(v) for v in runs.values()), default=0)}; medians.\n")
    present = [c for c in counters if any(c in r for rows in runs.values() for r in rows)]
    print("| benchmark | real time (us) | " + " | ".join(present) + " |")
    print("|---|---|" + "---|" * len(present))
    for name, rows in runs.items():
        if not re.search(args.filter, name):
            continue
        t = median(rows, "real_time")
        unit = rows[0].get("time_unit", "ns")
        t_us = t / {"ns": 1e3, "us": 1.0, "ms": 1e-3, "s": 1e-6}[unit] if t is not None else None
        label = rows[0].get("label", "")
        print(f"| {name}{' (' + label + ')' if label else ''} | {fmt(t_us)} | "
              + " | ".join(fmt(median(rows, c)) for c in present) + " |")
    for fast, slow, counter in args.ratio:
        f = [n for n in runs if re.search(fast, n)]
        s = [n for n in runs if re.search(slow, n)]
        if len(f) != 1 or len(s) != 1:
            print(f"\nratio: '{fast}' matched {len(f)} and '{slow}' matched {len(s)} benchmarks; need 1 each")
            continue
        if counter == "time":
            r = median(runs[s[0]], "real_time") / median(runs[f[0]], "real_time")
        else:
            r = median(runs[f[0]], counter) / median(runs[s[0]], counter)
        print(f"\nratio {f[0]} / {s[0]} ({counter}): **{r:.2f}x**")


if __name__ == "__main__":
    main()
