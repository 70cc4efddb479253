#!/usr/bin/env python3
"""Shrinks a fuzz crash input to a minimal one that still fails the same way.

    tests/fuzz/minimize.py build/sanitize/tests/fuzz/qmp_fuzz_maze CRASH_FILE OUT_FILE

Runs the target binary on candidates (its reproduce mode: one file argument) and keeps a
candidate when the run still fails with the first line of the original's "fuzz:" / assertion
report. Removes line ranges first, then character ranges, halving the chunk size (ddmin)."""
import os
import re
import subprocess
import sys
import tempfile


def signature(binary, data):
    with tempfile.NamedTemporaryFile(delete=False) as f:
        f.write(data)
        path = f.name
    try:
        r = subprocess.run([binary, path], capture_output=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "timeout"
    finally:
        os.unlink(path)
    if r.returncode == 0:
        return None
    err = r.stderr.decode(errors="replace")
    for line in err.splitlines():
        if "Assertion" in line or "invariant broken" in line or "ERROR: AddressSanitizer" in line or "runtime error" in line \
                or "exception escaped" in line or "TIMEOUT" in line:
            return re.sub(r"0x[0-9a-f]+|\d+", "N", line.split(": ", 1)[-1])[:80]
    return "exit %d" % r.returncode


def shrink(binary, units, join, want):
    n = max(1, len(units) // 2)
    while n >= 1:
        i = 0
        changed = False
        while i < len(units):
            cand = units[:i] + units[i + n:]
            if cand and signature(binary, join(cand)) == want:
                units = cand
                changed = True
            else:
                i += n
        if not changed:
            n //= 2
    return units


def main():
    binary, crash, out = sys.argv[1:4]
    data = open(crash, "rb").read()
    want = signature(binary, data)
    if want is None:
        sys.exit("the input does not fail")
    print("failure:", want)
    lines = shrink(binary, data.splitlines(keepends=True), lambda u: b"".join(u), want)
    chars = shrink(binary, list(b"".join(lines)), bytes, want)
    open(out, "wb").write(bytes(chars))
    print("minimal input (%d bytes) written to %s" % (len(chars), out))


if __name__ == "__main__":
    main()
