#!/usr/bin/python3
"""tools/rollout_summary.py against the evaluation that wrote its input: `qmp eval --env point
--policy expert --episodes 3 --record F --json J`, summarised per episode, must give per task the
JSON's episode count, successes, mean length and mean return; a column's min <= last <= max;
--task keeps one task; --label prefixes every row. A file that is not a recording, a missing
column and a step out of order are one-line errors. Exits 0 on success.

  rollout_summary_check.py QMP_BINARY
"""
import csv
import io
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.normpath(os.path.join(HERE, "..", "..", "tools", "rollout_summary.py"))


def fail(msg):
    sys.exit(f"rollout_summary_check: FAIL: {msg}")


def summary(*args):
    r = subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)
    return r.returncode, r.stdout, r.stderr


def main():
    qmp = sys.argv[1]
    with tempfile.TemporaryDirectory() as d:
        rec, js = os.path.join(d, "steps.csv"), os.path.join(d, "eval.json")
        subprocess.run([qmp, "eval", "--env", "point", "--policy", "expert", "--episodes", "3", "--threads", "1",
                        "--record", rec, "--json", js], check=True, capture_output=True)
        ev = json.load(open(js))
        code, out, err = summary(rec, "--column", "obs_0", "--label", "pt")
        if code != 0:
            fail(err)
        rows = list(csv.DictReader(io.StringIO(out)))
        for t in ev["tasks"]:
            mine = [r for r in rows if int(r["task"]) == t["task"]]
            if len(mine) != t["episodes"]:
                fail(f"task {t['task']}: {len(mine)} episodes, the evaluation counted {t['episodes']}")
            if sum(int(r["success"]) for r in mine) != t["successes"]:
                fail(f"task {t['task']}: successes differ from the evaluation's {t['successes']}")
            length = sum(int(r["steps"]) for r in mine) / len(mine)
            ret = sum(float(r["return"]) for r in mine) / len(mine)
            if abs(length - t["length_mean"]) > 1e-9 or abs(ret - t["return_mean"]) > 1e-4 * (1 + abs(ret)):
                fail(f"task {t['task']}: length {length}, return {ret} against {t['length_mean']}, {t['return_mean']}")
        for r in rows:
            if r["label"] != "pt" or not float(r["obs_0_min"]) <= float(r["obs_0_last"]) <= float(r["obs_0_max"]):
                fail(f"row {r}")
        code, out, _ = summary(rec, "--task", "1")
        if code != 0 or {r["task"] for r in csv.DictReader(io.StringIO(out))} != {"1"}:
            fail("--task 1 kept other tasks")

        bad = os.path.join(d, "bad.csv")
        lines = open(rec).read().splitlines()
        cases = [("not a recording", "a,b\n1,2\n", "not a `qmp eval --record` file"),
                 ("a step out of order", "\n".join([lines[0], lines[1].replace(",0,0,", ",0,5,", 1)]) + "\n",
                  "starts at step 5")]
        for name, text, expect in cases:
            open(bad, "w").write(text)
            code, _, err = summary(bad)
            if code == 0 or expect not in err or len(err.strip().splitlines()) != 1:
                fail(f"{name}: exit {code}, stderr {err!r}")
        code, _, err = summary(rec, "--column", "obs_99")
        if code == 0 or "obs_99" not in err:
            fail(f"a missing column: exit {code}, stderr {err!r}")
    print("rollout_summary_check: ok")


if __name__ == "__main__":
    main()
