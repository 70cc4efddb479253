# The example script and the Python-vs-C++ benchmark run (tiny sizes) and print what they claim.
import os
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def run(*args):
    return subprocess.run([sys.executable, *args], check=True, capture_output=True, text=True).stdout


def test_example_prints_success_for_every_family():
    out = run(os.path.join(ROOT, "tools/python/examples/random_and_expert.py"), "--episodes", "2")
    for name in ("maze", "reacher", "manipulation", "point"):
        assert f"{name}:" in out
    assert out.count("mean") == 4


def test_benchmark_prints_both_loops():
    out = run(os.path.join(ROOT, "bench/python/env_step_bench.py"), "--num-envs", "64", "--seconds", "0.02",
              "--repeats", "1", "--envs", "point,maze")
    assert "C++ env steps/s" in out and "Python env steps/s" in out
    assert "point" in out and "maze" in out


def test_eval_table_means_and_intervals(tmp_path):
    # Three runs of two tasks with known success rates: run means 0.5, 0.75, 1.0 (mean 0.75);
    # a group whose runs all score 0.4 has the degenerate interval [0.4, 0.4].
    import json
    for k, (a, b) in enumerate([(0.0, 1.0), (0.5, 1.0), (1.0, 1.0)]):
        (tmp_path / f"x-{k}.json").write_text(json.dumps({"tasks": [{"success_rate": a}, {"success_rate": b}]}))
    for k in range(2):
        (tmp_path / f"y-{k}.json").write_text(json.dumps({"tasks": [{"success_rate": 0.4}, {"success_rate": 0.4}]}))
    out = run(os.path.join(ROOT, "tools/eval_table.py"), f"x={tmp_path}/x-*.json", f"y={tmp_path}/y-*.json",
              "--reps", "4000")
    rows = {line.split("|")[1].strip(): line for line in out.splitlines() if line.startswith("| x") or line.startswith("| y")}
    x = rows["x"].split("|")
    assert x[2].strip() == "3"
    mean, interval = x[3].split("[")
    assert mean.strip() == "0.750"
    lo, hi = (float(v) for v in interval.rstrip("] ").split(","))
    assert 0.5 <= lo < 0.75 < hi <= 1.0
    assert x[4].strip() == "0.50" and x[5].strip() == "1.00"
    assert "0.400 [0.400, 0.400]" in rows["y"]
    bad = subprocess.run([sys.executable, os.path.join(ROOT, "tools/eval_table.py"), f"z={tmp_path}/none-*.json"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "no file matches" in bad.stderr
    # --score reads another field of the same files; a file without it is named.
    (tmp_path / "s-0.json").write_text(json.dumps({"tasks": [{"success_rate": 0, "subgoal_rate": 0.5, "stages_mean": 2.0},
                                                           {"success_rate": 0, "subgoal_rate": 1.0, "stages_mean": 1.0}]}))
    out = run(os.path.join(ROOT, "tools/eval_table.py"), f"s={tmp_path}/s-*.json", "--score", "subgoal", "--reps", "100")
    assert "mean subgoal success" in out and "| s | 1 | 0.750 [0.750, 0.750] | 0.50 | 1.00 |" in out
    out = run(os.path.join(ROOT, "tools/eval_table.py"), f"s={tmp_path}/s-*.json", "--score", "stages", "--reps", "100")
    assert "| s | 1 | 1.500 [1.500, 1.500] | 2.00 | 1.00 |" in out
    bad = subprocess.run([sys.executable, os.path.join(ROOT, "tools/eval_table.py"), f"x={tmp_path}/x-*.json",
                          "--score", "subgoal"], capture_output=True, text=True)
    assert bad.returncode != 0 and "lacks 'subgoal_rate'" in bad.stderr
