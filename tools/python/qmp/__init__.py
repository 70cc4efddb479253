"""qmp from Python: the batched multi-task envs as Gymnasium-style vector envs, their scripted
experts, and the trainer.

    import numpy as np, qmp
    env = qmp.make("maze", num_envs=4096, seed=0, threads=2)
    obs, info = env.reset()                                   # obs: (4096, 4) float32
    expert = qmp.expert(env)
    obs, reward, terminated, truncated, info = env.step(expert(obs))

Semantics (Gymnasium's vector envs with same-step autoreset: an instance that ends is reset
inside the same step(), as in qmp's trainer):
  * obs is the state to act on next; for an instance that ended this step it is already the
    first obs of its new episode, and info["final_obs"] holds the last obs of the old one.
  * info: final_obs (N, obs_dim), success (N,) bool for the transition just taken, task_id (N,)
    int32, invalid (N,) bool (a numerical blow-up: that transition must not be learned from),
    elapsed (N,) int32 steps into the current episode; for envs of several stages (the
    Reacher) subgoal (N,) bool, the step reached the goal of its stage (the authors' success
    rule), and stages (N,) uint8, stages its episode had completed after the step (one-stage
    envs repeat success in both).
  * Every array is a read-only numpy view on the env's own memory, the same object on every
    call and overwritten by the next step(): np.copy() what you keep.
  * actions: (N, act_dim) float32, finite; the env clips them to [-1, 1]. Anything else raises.

threads=T: the env's own OpenMP loops run on T threads (a num_threads clause on each loop;
omp_set_num_threads and the rest of the process are untouched). 0: OpenMP's default, i.e.
OMP_NUM_THREADS or every core. The GIL is released while the env steps, so Python threads
may step different envs at once; one env takes one call at a time (a second thread's call
raises RuntimeError instead of racing).
"""

import json
import os

import numpy as np

from . import _qmp

__all__ = ["make", "expert", "evaluate", "train", "env_names", "VectorEnv", "Expert", "EnvSpec"]

EnvSpec = _qmp.EnvSpec


def _option_text(key, value, true="1", false="0"):
    """An env option (booleans 1/0) or trainer --set value (TOML: true/false) as text."""
    if isinstance(value, bool):
        return true if value else false
    if isinstance(value, (int, float, str, os.PathLike)):
        return os.fspath(value) if isinstance(value, os.PathLike) else str(value)
    raise TypeError(f"option {key}={value!r}: expected a str, int, float, bool or path")


def _check_seed(seed, where):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**63:
        raise ValueError(f"{where}: seed={seed!r}: expected a whole number in [0, 2^63)")
    return int(seed)


def _check_count(value, name, low):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < low:
        raise ValueError(f"{name}={value!r}: expected a whole number >= {low}")
    return int(value)


class VectorEnv:
    """num_envs instances of one env family, stepped together (see the module docstring)."""

    def __init__(self, name, num_envs, seed, threads, options):
        self._env = _qmp.Env(name, num_envs, seed, threads, options)
        self.num_envs = self._env.num_envs
        self.spec = self._env.spec

    def reset(self, *, seed=None, options=None):
        """Resets every instance; later resets continue the random streams. seed: rebuilds the
        env with its streams restarted from seed (reset(seed=s) gives the starts of
        make(..., seed=s)); the arrays returned from then on are new views, the old ones stay
        valid (and keep the old env's memory)."""
        if options:
            raise ValueError("reset(options=...): not supported; env options go to qmp.make(name, **options)")
        if seed is not None:
            seed = _check_seed(seed, "reset")
        return self._env.reset(seed)

    def step(self, actions):
        return self._env.step(actions)

    def close(self):
        """Nothing to release: the memory goes with the object (and the views that outlive it)."""

    @property
    def threads(self):
        return self._env.threads

    @property
    def seed(self):
        return self._env.seed

    @property
    def blowup_count(self):
        """Instances reset after a numerical blow-up since the env was made."""
        return self._env.blowup_count

    def __repr__(self):
        return f"qmp.VectorEnv({self.spec.name!r}, num_envs={self.num_envs}, seed={self.seed}, threads={self.threads})"


def make(name, num_envs=1, seed=0, threads=0, **options):
    """A batched env of family `name` (qmp.env_names()); options are the family's own
    (`qmp eval --set env.KEY=VALUE`), e.g. make("maze", maze="layout.toml", frame="centred").
    Tasks are assigned round-robin: instance i runs task i % n_task."""
    if not isinstance(name, str):
        raise TypeError(f"make: name must be a str (one of {env_names()}), got {type(name).__name__}")
    num_envs = _check_count(num_envs, "num_envs", 1)
    threads = _check_count(threads, "threads", 0)
    seed = _check_seed(seed, "make")
    return VectorEnv(name, num_envs, seed, threads, {k: _option_text(k, v) for k, v in options.items()})


class Expert:
    """The env family's scripted expert (what `qmp eval --policy expert` runs). It reads the
    env's own state, so it follows one env; expert(obs) returns (N, act_dim) float32 actions."""

    def __init__(self, env):
        if not isinstance(env, VectorEnv):
            raise TypeError(f"expert: expected an env from qmp.make, got {type(env).__name__}")
        self._env = env
        self._expert = _qmp.Expert(env._env)

    def __call__(self, obs=None):
        return self._expert.act()


def expert(env):
    """The scripted expert of env's family, acting for every instance of env."""
    return Expert(env)


def evaluate(env, policy):
    """`qmp eval`'s rule (rl::evaluate) in numpy: resets env, then every instance runs exactly
    one episode, to its first end; an episode succeeds if any of its steps reported success,
    and a blow-up is a failure. policy(obs) -> (N, act_dim) float32 actions. Returns a list,
    per task, of dicts: episodes, successes, success_rate, blowups, return_mean, length_mean;
    for envs of several stages (the Reacher) also subgoal_successes, subgoal_rate (the authors'
    rule: some step reached its stage's goal) and stages_mean (stages completed per episode)."""
    n, n_task = env.num_envs, env.spec.n_task
    obs, info = env.reset()
    task = info["task_id"].copy()
    success = np.zeros(n, bool)
    subgoal = np.zeros(n, bool)
    stages = np.zeros(n, np.int64)
    counted = np.zeros(n, bool)
    won = np.zeros(n, bool)
    blown = np.zeros(n, bool)
    ret = np.zeros(n)
    length = np.zeros(n)
    for k in range(env.spec.max_episode_steps):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        live = ~counted
        ret[live] += reward[live]
        success[live] |= info["success"][live]
        subgoal[live] |= info["subgoal"][live]
        stages[live] = np.maximum(stages[live], info["stages"][live])
        ended = live & (terminated | truncated | info["invalid"])
        won[ended] = success[ended] & ~info["invalid"][ended]
        blown[ended] = info["invalid"][ended]
        length[ended] = k + 1
        counted |= ended
        if counted.all():
            break
    if not counted.all():
        raise RuntimeError(f"evaluate: {int((~counted).sum())} episodes did not end within max_episode_steps")
    # A blow-up is a failure on every count.
    subgoal &= ~blown
    stages[blown] = 0
    out = []
    for t in range(n_task):
        m = task == t
        e = int(m.sum())
        out.append({"task": t, "name": env.spec.task_names[t], "episodes": e, "successes": int(won[m].sum()),
                    "success_rate": float(won[m].mean()) if e else 0.0, "blowups": int(blown[m].sum()),
                    "return_mean": float(ret[m].mean()) if e else 0.0,
                    "length_mean": float(length[m].mean()) if e else 0.0})
        if env.spec.n_stages > 1:
            out[-1].update({"subgoal_successes": int(subgoal[m].sum()),
                            "subgoal_rate": float(subgoal[m].mean()) if e else 0.0,
                            "stages_mean": float(stages[m].mean()) if e else 0.0})
    return out


def env_names():
    return _qmp.env_names()


def train(env, method, out, seed=0, *, preset="", env_steps=None, threads=0, quiet=True, resume=False,
          sets=None, **more_sets):
    """Runs `qmp train` in this process and returns the run's summary.json as a dict.

    Config overrides are the CLI's --set KEY=VALUE: pass sets={"sac.batch_size": 64}, or
    keyword arguments with "__" for the dot (sac__batch_size=64). threads: train.threads (the
    process's OpenMP thread count is restored afterwards). The GIL is released while training.
    Ctrl-C stops the run at its next checkpoint and a second one at once, as with `qmp train`;
    either raises KeyboardInterrupt saying where the run stands. With resume=True the run
    continues from out."""
    all_sets = dict(sets or {})
    for k, v in more_sets.items():
        all_sets[k.replace("__", ".")] = v
    texts = []
    for k, v in all_sets.items():
        if isinstance(v, str):
            v = json.dumps(v)  # a TOML basic string, so "64" stays a string
        elif isinstance(v, (list, tuple)):
            v = "[" + ", ".join(json.dumps(x) if isinstance(x, str) else _option_text(k, x, "true", "false") for x in v) + "]"
        else:
            v = _option_text(k, v, "true", "false")
        texts.append(f"{k}={v}")
    if not resume:
        texts.append(f"train.seed={_check_seed(seed, 'train')}")
        if env_steps is not None:
            texts.append(f"train.env_steps={_check_count(env_steps, 'env_steps', 1)}")
        if threads:
            texts.append(f"train.threads={_check_count(threads, 'threads', 0)}")
    out = os.fspath(out)
    _qmp.train(env, method, preset, [] if resume else texts, out, resume, quiet)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)
