# qmp.train runs the trainer in-process on a tiny budget and returns summary.json.
import json
import signal
import subprocess
import sys
import time

import qmp


def test_train_tiny_budget(tmp_path):
    out = tmp_path / "run"
    before = qmp._qmp.omp_max_threads()
    summary = qmp.train(env="point", method="qmp", seed=3, out=out, env_steps=1000, threads=1,
                        sets={"eval.interval": 500, "eval.episodes": 2}, train__min_buffer=32)
    assert summary == json.loads((out / "summary.json").read_text())
    assert summary["env_steps"] >= 1000
    assert qmp._qmp.omp_max_threads() == before  # the trainer's omp_set_num_threads is undone
    config = (out / "config.toml").read_text()
    assert "seed = 3" in config and "min_buffer = 32" in config


def test_ctrl_c_stops_at_the_next_checkpoint_and_resume_finishes(tmp_path):
    # The run in a child Python, so that its SIGINT is Python's own (KeyboardInterrupt).
    out = tmp_path / "run"
    script = (
        "import sys, qmp\n"
        "try:\n"
        "    qmp.train(env='point', method='qmp', out=sys.argv[1], env_steps=16000, threads=1,\n"
        "              sets={'eval.interval': 1000, 'train.checkpoint_every': 2, 'sac.hidden': [32, 32],\n"
        "                    'sac.batch_size': 32, 'train.min_buffer': 64, 'eval.episodes': 2})\n"
        "except KeyboardInterrupt as e:\n"
        "    print('KeyboardInterrupt:', e)\n"
        "    sys.exit(3)\n")
    child = subprocess.Popen([sys.executable, "-c", script, str(out)], stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    progress = out / "progress.csv"
    while not (progress.exists() and len(progress.read_text().splitlines()) >= 2):
        assert child.poll() is None and time.monotonic() < deadline, "the run ended before its first evaluation"
        time.sleep(0.005)
    child.send_signal(signal.SIGINT)
    text, _ = child.communicate(timeout=300)
    assert child.returncode == 3, text
    assert "KeyboardInterrupt: train: " in text and "at its checkpoint" in text, text
    assert not (out / "summary.json").exists()
    last = int(progress.read_text().splitlines()[-1].split(",")[0])
    assert last % 2000 == 0 and last < 16000, last  # stopped at a checkpoint, before the budget
    summary = qmp.train(env="point", method="qmp", out=out, resume=True)
    assert summary["env_steps"] == 16000
