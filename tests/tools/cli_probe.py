#!/usr/bin/python3
"""A hostile user at the command line: random qmp command lines built from every subcommand's
flags and a list of hostile values (NaN, huge and negative numbers, empty strings, newlines,
devices, FIFOs, directories, damaged run directories). Every case must end in a clean exit:

  - no signal (a crash, or a sanitizer abort when the binary is built with them),
  - no hang (each case has a time limit),
  - a failure is reported on stderr as one 'qmp...: error: ...' line.

Deterministic for a given --seed; the cases it runs are time-boxed (--seconds). On a failure it
prints the command line, so it can be replayed by hand.

  tests/tools/cli_probe.py build/release/qmp [--seed N] [--seconds S] [--cases N]
"""
import argparse
import os
import random
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

# Small, fast runs whatever else a case sets; a case may still override them.
TINY = ["--env-steps", "400", "--set", "sac.hidden=[16,16]", "--set", "sac.batch_size=16",
        "--set", "train.min_buffer=32", "--set", "eval.interval=200", "--set", "eval.episodes=2"]

NUMBERS = ["0", "1", "-1", "2", "nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-46", "1e39", "4.9e-324",
           "18446744073709551615", "18446744073709551616", "9223372036854775808", "-9223372036854775809",
           "0x10", "1_000", "1e", ".", "+", "00", "3.5", "1e10", "65537", "100000000"]
WORDS = ["", " ", "a\nb", "\t", "abc", "-", "--", "=", "point", "maze", "reacher", "qmp", "separated", "dnc",
         "qmp-domain", "expert", "random", "md", "csv", "json", "fp32", "bf16", "auto", "bf16-amx", "[]", "[0]",
         "[1,2]", "[65536,65536]", "\"x\"", "true", "0-1", "1-2-3", "5-2", "qmp:separated", "qmp:", ":",
         "sac.precision", "train.seed", "ü", "\x7f", "x" * 5000]
KEYS = ["sac.lr", "sac.hidden", "sac.batch_size", "sac.gamma", "sac.precision", "sac.backend", "sac.activation",
        "train.seed", "train.env_steps", "train.threads", "train.replay_capacity", "train.min_buffer",
        "train.steps_per_update", "train.grad_steps", "train.checkpoint_every", "train.method", "eval.interval",
        "eval.episodes", "env.name", "env.n_per_task", "env.maze", "env.model", "env.tasks", "env.max_steps",
        "qswitch.critic", "qswitch.score", "qswitch.hold", "qswitch.domain", "dnc.beta", "no.such", "sac", "",
        "sac.lr.x", "env."]


# Flags whose large valid values are slow rather than wrong (a long run, many episodes, many
# bootstrap replications): probed with bad values and small good ones only.
COSTLY = {"--env-steps": ["0", "-1", "nan", "1e308", "abc", "", "400", "18446744073709551616", "2.5"],
          "--episodes": ["0", "-1", "nan", "abc", "", "1", "3", "1000001"],
          "--reps": ["0", "99", "nan", "", "100", "200", "10000001"],
          "--seconds": NUMBERS[:12] + ["0.02", "0.01", "61", ""]}


class Probe:
    def __init__(self, qmp, rng, scratch):
        self.qmp, self.rng, self.scratch = qmp, rng, scratch
        self.paths = self.make_paths()

    def make_paths(self):
        s = self.scratch
        os.mkfifo(os.path.join(s, "fifo"))
        os.makedirs(os.path.join(s, "dir"), exist_ok=True)
        with open(os.path.join(s, "garbage.toml"), "wb") as f:
            f.write(bytes(self.rng.randrange(256) for _ in range(2000)))
        with open(os.path.join(s, "empty"), "w"):
            pass
        os.symlink("/dev/null", os.path.join(s, "link"))
        # A real run and damaged copies of it.
        run = os.path.join(s, "run")
        subprocess.run([self.qmp, "train", "--env", "point", "--method", "qmp", "--out", run, "--quiet"] + TINY,
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)
        damaged = []
        for name, damage in [("flip", self.flip_checkpoint), ("cut", self.cut_checkpoint),
                             ("cfg", self.edit_config), ("csv", self.damage_csv), ("lockstale", self.stale_lock)]:
            d = os.path.join(s, "run-" + name)
            shutil.copytree(run, d)
            damage(d)
            damaged.append(d)
        return [os.path.join(s, p) for p in ("fifo", "dir", "garbage.toml", "empty", "link", "nowhere/x")] + \
            ["/dev/zero", "/dev/null", "/dev/full", "/proc/self/mem", "/", "", run] + damaged

    def flip_checkpoint(self, d):
        p = os.path.join(d, "checkpoint.bin")
        b = bytearray(open(p, "rb").read())
        b[self.rng.randrange(len(b))] ^= 1 << self.rng.randrange(8)
        open(p, "wb").write(b)

    def cut_checkpoint(self, d):
        p = os.path.join(d, "checkpoint.bin")
        b = open(p, "rb").read()
        open(p, "wb").write(b[: self.rng.randrange(len(b))])

    def edit_config(self, d):
        p = os.path.join(d, "config.toml")
        t = open(p).read()
        open(p, "w").write(t[: self.rng.randrange(len(t))])

    def damage_csv(self, d):
        p = os.path.join(d, "progress.csv")
        t = open(p).read()
        i = self.rng.randrange(len(t))
        open(p, "w").write(t[:i] + self.rng.choice(["nan", ",", "\n", "9e99", "-", ""]) + t[i + 1:])

    def stale_lock(self, d):
        open(os.path.join(d, "train.lock"), "w").write("qmp train, pid 4194999 on elsewhere\n")

    # ---- case generation -------------------------------------------------------------------
    def value(self):
        r = self.rng.random()
        if r < 0.4:
            return self.rng.choice(NUMBERS)
        if r < 0.75:
            return self.rng.choice(WORDS)
        return self.rng.choice(self.paths)

    def set_arg(self):
        return self.rng.choice(KEYS) + "=" + self.value()

    def out_dir(self):
        if self.rng.random() < 0.3:
            return self.rng.choice(self.paths)
        return os.path.join(self.scratch, "out%d" % self.rng.randrange(1 << 30))

    def case(self):
        cmd = self.rng.choice(["info", "eval", "train", "train", "train", "report", "report", "model", "profile",
                               "bench", "bogus", ""])
        args = [cmd] if cmd else []
        flags = {
            "info": ["--threads", "--seconds"],
            "eval": ["--env", "--policy", "--set", "--episodes", "--seed", "--json", "--threads"],
            "train": ["--env", "--method", "--seed", "--seeds", "--env-steps", "--threads", "--set", "--preset",
                      "--resume", "--allow-backend-change", "--quiet", "--plain"],
            "report": ["--format", "--at-steps", "--reps", "--seed", "--confidence", "--threshold", "--compare",
                       "--group-by", "--window", "--change-level", "--plots"],
            "model": ["--help", "--no-such-flag"],
            "profile": ["--set", "--preset", "--no-such-flag"],
            "bench": ["--threads", "--json", "--no-such-flag"],
        }.get(cmd, ["--help", "--version", "--no-such-flag"])
        bare = {"--resume", "--allow-backend-change", "--quiet", "--plain", "--help", "--version"}
        chosen = [self.rng.choice(flags) for _ in range(self.rng.randrange(0, 4))]
        if cmd == "eval":
            args += ["--env", self.rng.choice(["point", "maze", "reacher", self.value()])]
            if "--episodes" not in chosen:
                args += ["--episodes", "2"]
        if cmd == "info" and "--seconds" not in chosen:
            args += ["--seconds", "0.02"]
        resume = cmd == "train" and self.rng.random() < 0.3
        if resume:  # continue the real run, a damaged copy, or something that is no run at all
            args += ["--resume", "--out", self.rng.choice(self.paths)]
            if "--env-steps" not in chosen:
                args += ["--env-steps", self.rng.choice(["400", "800"])]
        elif cmd == "train":
            args += ["--env", self.rng.choice(["point", "point", "maze", "reacher", self.value()]),
                     "--method", self.rng.choice(["qmp", "separated", "dnc", self.value()]), "--out", self.out_dir()]
        if cmd == "report":
            args += [self.rng.choice(self.paths) for _ in range(self.rng.randrange(1, 3))]
        if cmd == "model":  # the probe's files are runs and damaged copies, never a model
            args += [self.rng.choice(["info", "check", "bogus"])] if self.rng.random() < 0.9 else []
            args += [self.rng.choice(self.paths + [self.value()])]
        if cmd == "profile":
            args += ["--env", self.rng.choice(["point", self.value()]), "--method",
                     self.rng.choice(["qmp", self.value()]), "--env-steps", "400", "--threads", "1"]
        if cmd == "bench":  # a family name that cannot exist: a real benchmark run is minutes
            args += ["--families", "no-such-" + self.value()]
        for f in chosen:
            if f in bare:
                args.append(f)
            elif f == "--set":
                args += [f, self.set_arg()]
            elif f in COSTLY:
                args += [f, self.rng.choice(COSTLY[f])]
            else:
                args += [f, self.value()]
        if cmd == "train" and not resume:
            args += TINY[2:] if "--env-steps" in chosen else TINY
        if cmd == "info" and "--threads" in args:  # the peak loop at many threads is slow, not wrong
            args[args.index("--threads") + 1] = "1"
        return args

    # ---- checking --------------------------------------------------------------------------
    def run(self, args, timeout):
        env = dict(os.environ, OMP_NUM_THREADS="2")
        try:
            p = subprocess.run([self.qmp] + args, stdin=subprocess.DEVNULL, capture_output=True, timeout=timeout,
                               env=env, cwd=self.scratch)
        except subprocess.TimeoutExpired:
            return "hang (no exit within %d s)" % timeout
        if p.returncode < 0:
            return "killed by signal %d" % -p.returncode
        err = p.stderr.decode("utf-8", "replace")
        if "Sanitizer" in err or "runtime error:" in err:
            return "sanitizer report:\n" + err[-3000:]
        if p.returncode != 0:
            errors = [l for l in err.splitlines() if ": error: " in l]
            if len(errors) != 1 or not errors[0].startswith("qmp"):
                return "exit %d without exactly one 'qmp...: error:' line; stderr:\n%s" % (p.returncode, err[-2000:])
        return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("qmp")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--cases", type=int, default=100000)
    ap.add_argument("--timeout", type=int, default=60)
    a = ap.parse_args()
    scratch = tempfile.mkdtemp(prefix="qmp_cli_probe_")
    failures, n, start = 0, 0, time.time()
    try:
        probe = Probe(os.path.abspath(a.qmp), random.Random(a.seed), scratch)
        while n < a.cases and time.time() - start < a.seconds:
            args = probe.case()
            n += 1
            why = probe.run(args, a.timeout)
            if why:
                failures += 1
                print("FAIL case %d: qmp %s\n  %s" % (n, " ".join(shlex.quote(x) for x in args), why), flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print("cli probe: seed %d, %d cases in %.0f s, %d failed" % (a.seed, n, time.time() - start, failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
