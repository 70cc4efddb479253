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
