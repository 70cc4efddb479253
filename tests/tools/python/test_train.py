# qmp.train runs the trainer in-process on a tiny budget and returns summary.json.
import json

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
