// _qmp: the C++ side of the qmp Python package (tools/python/qmp/__init__.py is the public face).
//
// Env is a Gymnasium-style vector env over one sim::BatchEnv. Its arrays are numpy views on the
// env's own blocks, made once and returned by every reset()/step(): no copy per step. The views
// are read-only (writing into them would corrupt the env's state) and each holds the C++ env
// alive through a capsule, so a view kept after its Env is gone stays valid. The blocks are
// overwritten in place by the next step(): copy an array to keep it.
//
// The GIL is released while the env steps, an expert acts and the trainer runs (which asks
// Python for Ctrl-C every 50 ms: see train()). Bad input
// raises (TypeError / ValueError / RuntimeError) before anything reaches the env.
#include <omp.h>

#include <cstdio>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rl/config/train_config.hpp"
#include "rl/trainer/trainer.hpp"
#include "sim/registry.hpp"

namespace py = pybind11;

namespace qmp::python {

namespace {

constexpr int kMaxEnvs = 1 << 24;

// A read-only numpy view of n_rows x n_cols (or n_rows when n_cols == 0) elements at p, owned by
// `owner` (a capsule holding the C++ env).
py::array view(const py::dtype& dt, const void* p, py::ssize_t n_rows, py::ssize_t n_cols, const py::object& owner) {
  const py::ssize_t item = dt.itemsize();
  py::array a = n_cols > 0 ? py::array(dt, {n_rows, n_cols}, {n_cols * item, item}, p, owner)
                           : py::array(dt, {n_rows}, {item}, p, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

struct Spec {
  std::string name;
  int num_envs = 0, obs_dim = 0, act_dim = 0, n_task = 0, max_episode_steps = 0, n_stages = 1;
  std::vector<std::string> task_names;
  py::array obs_low, obs_high, act_low, act_high;
  sim::EnvOptions options;
};

class Env;

// One call at a time per env: the GIL is released while it steps, so a second Python thread
// could otherwise step it, or rebuild it under the first one's feet. Checked and set under the GIL.
class InUse {
 public:
  InUse(bool& busy, const char* where) : busy_(busy) {
    if (busy_) throw std::runtime_error(std::string(where) + ": the env is in use by another thread (one call at a time per env)");
    busy_ = true;
  }
  ~InUse() { busy_ = false; }
  InUse(const InUse&) = delete;
  InUse& operator=(const InUse&) = delete;

 private:
  bool& busy_;
};

// An expert bound to one Env. The Env tells it about every step (observe_step) and rebuilds it
// when reset(seed=...) rebuilds the C++ env.
struct ExpertSlot {
  std::unique_ptr<sim::BatchPolicy> policy;
};

class Env : public std::enable_shared_from_this<Env> {
 public:
  Env(const std::string& name, int num_envs, uint64_t seed, int threads, sim::EnvOptions options)
      : family_(&sim::find_env_family(name)), n_(num_envs), threads_(threads), options_(std::move(options)) {
    if (num_envs < 1 || num_envs > kMaxEnvs)
      throw std::invalid_argument("num_envs=" + std::to_string(num_envs) + ": expected 1.." + std::to_string(kMaxEnvs));
    if (threads < 0 || threads > 1024)
      throw std::invalid_argument("threads=" + std::to_string(threads) + ": expected 0 (the OpenMP default) .. 1024");
    build(seed);
  }

  const sim::BatchEnv& env() const { return *env_; }
  int num_envs() const { return n_; }
  int threads() const { return threads_; }
  uint64_t seed() const { return env_->seed(); }
  bool was_reset() const { return was_reset_; }
  bool& busy() { return busy_; }

  py::tuple reset(std::optional<uint64_t> seed) {
    InUse guard(busy_, "Env.reset");
    if (seed) build(*seed);  // the streams restart from the seed: a new C++ env
    {
      py::gil_scoped_release nogil;
      env_->reset_all();  // as rl::evaluate: experts are told about steps only
    }
    was_reset_ = true;
    py::dict info;
    info["task_id"] = task_id_;
    return py::make_tuple(obs_, info);
  }

  py::tuple step(const py::handle& actions) {
    if (!was_reset_) throw std::runtime_error("Env.step: call env.reset() before the first step()");
    py::array_t<float, py::array::c_style> a = checked_actions(actions, "Env.step");
    InUse guard(busy_, "Env.step");
    {
      py::gil_scoped_release nogil;
      env_->step(a.data());
      for_each_expert([&](sim::BatchPolicy& p) { p.observe_step(*env_); });
    }
    py::dict info;
    info["final_obs"] = final_obs_;
    info["success"] = success_;
    info["subgoal"] = subgoal_;
    info["stages"] = stages_;
    info["task_id"] = task_id_;
    info["invalid"] = invalid_;
    info["elapsed"] = elapsed_;
    return py::make_tuple(obs_, reward_, terminated_, truncated_, info);
  }

  Spec spec() const {
    const sim::BatchSpec& s = env_->spec();
    Spec out{s.name, n_, s.obs_dim, s.act_dim, s.n_task, s.max_episode_steps, s.n_stages, env_->task_names(), {}, {}, {}, {},
             options_};
    out.obs_low = py::array_t<float>(s.obs_dim, env_->obs_low().data());
    out.obs_high = py::array_t<float>(s.obs_dim, env_->obs_high().data());
    // The batch interface's action box (sim/batch.hpp).
    const std::vector<float> lo(s.act_dim, -1.0f), hi(s.act_dim, 1.0f);
    out.act_low = py::array_t<float>(s.act_dim, lo.data());
    out.act_high = py::array_t<float>(s.act_dim, hi.data());
    return out;
  }

  // The C++ loop the Python one is measured against (bench/python/env_step_bench.py): `steps`
  // env steps on action blocks cycled from (K, N, act_dim), no Python in between. Seconds.
  double cxx_loop(const py::array_t<float, py::array::c_style>& blocks, int steps) {
    if (!was_reset_) throw std::runtime_error("Env._cxx_loop: call env.reset() first");
    const py::ssize_t per = static_cast<py::ssize_t>(n_) * env_->act_dim();
    if (blocks.ndim() != 3 || blocks.shape(1) != n_ || blocks.shape(2) != env_->act_dim() || blocks.shape(0) < 1)
      throw py::value_error("Env._cxx_loop: blocks must have shape (K, num_envs, act_dim)");
    const float* p = blocks.data();
    const py::ssize_t k = blocks.shape(0);
    InUse guard(busy_, "Env._cxx_loop");
    py::gil_scoped_release nogil;
    const auto t0 = std::chrono::steady_clock::now();
    for (int s = 0; s < steps; ++s) env_->step(p + (s % k) * per);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  std::shared_ptr<ExpertSlot> add_expert() {
    auto slot = std::make_shared<ExpertSlot>();
    slot->policy = family_->make_expert(*env_);
    experts_.push_back(slot);
    return slot;
  }

  // actions as (N, act_dim) C-contiguous float32, finite; anything else raises naming what is wrong.
  py::array_t<float, py::array::c_style> checked_actions(const py::handle& actions, const char* where) const {
    const std::string shape = "(" + std::to_string(n_) + ", " + std::to_string(env_->act_dim()) + ")";
    if (!py::isinstance<py::array>(actions))
      throw py::type_error(std::string(where) + ": actions must be a numpy float32 array of shape " + shape + ", got " +
                           std::string(py::str(py::type::of(actions)).cast<std::string>()));
    py::array arr = py::reinterpret_borrow<py::array>(actions);
    if (!arr.dtype().is(py::dtype::of<float>()))
      throw py::type_error(std::string(where) + ": actions must have dtype float32, got " +
                           py::str(arr.dtype()).cast<std::string>() + " (use actions.astype(numpy.float32))");
    if (arr.ndim() != 2 || arr.shape(0) != n_ || arr.shape(1) != env_->act_dim()) {
      std::string got = "(";
      for (py::ssize_t d = 0; d < arr.ndim(); ++d) got += (d ? ", " : "") + std::to_string(arr.shape(d));
      got += arr.ndim() == 1 ? ",)" : ")";
      throw py::value_error(std::string(where) + ": actions must have shape (num_envs, act_dim) = " + shape + ", got " + got);
    }
    auto c = py::array_t<float, py::array::c_style>::ensure(arr);  // copies only a strided array
    const float* p = c.data();
    const py::ssize_t d = env_->act_dim(), total = static_cast<py::ssize_t>(n_) * d;
    // Branch-free over the exponent bits (all ones: inf or nan), so it vectorises; the index
    // of the first bad entry is looked for only when there is one.
    uint32_t bad = 0;
    for (py::ssize_t j = 0; j < total; ++j) bad |= (std::bit_cast<uint32_t>(p[j]) & 0x7f800000u) == 0x7f800000u;
    if (bad)
      for (py::ssize_t j = 0; j < total; ++j)
        if (!std::isfinite(p[j]))
          throw py::value_error(std::string(where) + ": actions[" + std::to_string(j / d) + ", " + std::to_string(j % d) +
                                "] is " + (std::isnan(p[j]) ? "nan" : "inf") + "; actions must be finite (the env clips them to [-1, 1])");
    return c;
  }

 private:
  void build(uint64_t seed) {
    std::shared_ptr<sim::BatchEnv> env = family_->make(n_, seed, options_);
    env->set_threads(threads_);
    // The views' owner: a capsule holding the C++ env, so a view outlives nothing it points into.
    auto* keep = new std::shared_ptr<sim::BatchEnv>(env);
    py::capsule owner(keep, [](void* p) { delete static_cast<std::shared_ptr<sim::BatchEnv>*>(p); });
    const sim::BatchEnv& e = *env;
    const py::ssize_t n = e.n_env(), od = e.obs_dim();
    const py::dtype f32 = py::dtype::of<float>(), b = py::dtype::of<bool>(), i32 = py::dtype::of<int32_t>();
    static_assert(sizeof(bool) == sizeof(uint8_t), "the flag blocks are uint8 0/1, viewed as numpy bool");
    obs_ = view(f32, e.obs(), n, od, owner);
    final_obs_ = view(f32, e.final_obs(), n, od, owner);
    reward_ = view(f32, e.reward().data(), n, 0, owner);
    terminated_ = view(b, e.terminated().data(), n, 0, owner);
    truncated_ = view(b, e.truncated().data(), n, 0, owner);
    success_ = view(b, e.success().data(), n, 0, owner);
    subgoal_ = view(b, e.subgoal().data(), n, 0, owner);
    stages_ = view(py::dtype::of<uint8_t>(), e.stages().data(), n, 0, owner);
    invalid_ = view(b, e.invalid().data(), n, 0, owner);
    task_id_ = view(i32, e.task_ids().data(), n, 0, owner);
    elapsed_ = view(i32, e.elapsed().data(), n, 0, owner);
    env_ = std::move(env);
    was_reset_ = false;
    // Experts hold references into the old env: rebuild them on the new one.
    for (auto it = experts_.begin(); it != experts_.end();)
      if (auto slot = it->lock()) {
        slot->policy = family_->make_expert(*env_);
        ++it;
      } else {
        it = experts_.erase(it);
      }
  }

  template <class F>
  void for_each_expert(F&& f) {
    for (const auto& w : experts_)
      if (auto slot = w.lock()) f(*slot->policy);
  }

  const sim::EnvFamily* family_;
  int n_;
  int threads_;
  sim::EnvOptions options_;
  std::shared_ptr<sim::BatchEnv> env_;
  bool was_reset_ = false;
  bool busy_ = false;
  std::vector<std::weak_ptr<ExpertSlot>> experts_;
  py::array obs_, final_obs_, reward_, terminated_, truncated_, success_, subgoal_, stages_, invalid_, task_id_, elapsed_;
};

// The family's scripted expert acting on an Env's current state (the obs argument, when given,
// must be that Env's obs: the experts read the env's state directly).
class Expert {
 public:
  explicit Expert(std::shared_ptr<Env> env) : env_(std::move(env)), slot_(env_->add_expert()) {}
  py::array_t<float> act() {
    if (!env_->was_reset()) throw std::runtime_error("expert: call env.reset() before asking the expert for actions");
    InUse guard(env_->busy(), "expert");
    const sim::BatchEnv& e = env_->env();
    py::array_t<float> out({static_cast<py::ssize_t>(e.n_env()), static_cast<py::ssize_t>(e.act_dim())});
    float* p = out.mutable_data();
    {
      py::gil_scoped_release nogil;
      slot_->policy->act(e, p);
    }
    return out;
  }

 private:
  std::shared_ptr<Env> env_;  // keeps the Env (and so the expert's env) alive
  std::shared_ptr<ExpertSlot> slot_;
};

// rl::train with the config resolved as `qmp train` resolves it (the trainer changes no
// process-wide state: its threads are train.threads).
py::dict train(const std::string& env, const std::string& method, const std::string& preset,
               const std::vector<std::string>& sets, const std::string& out, bool resume, bool quiet) {
  if (out.empty()) throw std::invalid_argument("train: out must name the run directory");
  rl::TrainConfig cfg;
  if (resume) {
    if (!sets.empty()) throw std::invalid_argument("train: resume continues with the run's own config.toml; give no sets");
  } else {
    cfg = rl::resolve_config(env, method, preset, sets);
  }
  rl::TrainHooks hooks;
  if (!quiet)  // plain lines: Python's stdout is rarely a terminal a progress bar suits
    hooks.progress = [](const rl::TrainProgress& p) {
      using Kind = rl::TrainProgress::Kind;
      if (p.kind == Kind::kStep) return;
      if (!p.text.empty()) {
        std::printf("%s: %s\n", p.dir.c_str(), p.text.c_str());
      } else {
        std::printf("%s %s seed %llu: step %lld/%lld  success %.3f  %.0f env steps/s\n", p.env.c_str(),
                    p.method.c_str(), static_cast<unsigned long long>(p.seed), static_cast<long long>(p.env_steps),
                    static_cast<long long>(p.env_steps_total), p.success, p.env_steps_per_s);
      }
      std::fflush(stdout);
    };
  // Ctrl-C, as in `qmp train`: the first stops the run at its next checkpoint, a second at once.
  // Python runs its signal handlers only when asked (the GIL is released here), so the trainer's
  // poll asks it, at most every 50 ms; each KeyboardInterrupt it raises is one request.
  int requests = 0;
  auto last_poll = std::chrono::steady_clock::now();
  hooks.stop_request = [&]() {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_poll >= std::chrono::milliseconds(50)) {
      last_poll = now;
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) {
        PyErr_Clear();
        ++requests;
      }
    }
    return rl::TrainHooks::stop_after(requests);
  };
  rl::TrainResult r;
  {
    py::gil_scoped_release nogil;
    r = rl::train(cfg, out, resume, hooks);
  }
  if (r.stopped) {
    PyErr_SetString(PyExc_KeyboardInterrupt,
                    ("train: " + out + " stopped " + rl::where_stopped(r, "qmp.train(..., resume=True)")).c_str());
    throw py::error_already_set();
  }
  py::dict d;
  d["final_success_mean"] = r.final_success_mean;
  d["final_success"] = r.final_success;
  d["env_steps"] = r.env_steps;
  d["wall_s"] = r.wall_s;
  d["evaluations"] = r.evaluations;
  d["finished"] = r.finished;
  return d;
}

}  // namespace

}  // namespace qmp::python

using namespace qmp;
using namespace qmp::python;

PYBIND11_MODULE(_qmp, m) {
  m.doc() = "qmp's batched envs, scripted experts and trainer (use the qmp package, not _qmp)";

  py::class_<Spec>(m, "EnvSpec", "What an env is: sizes, bounds, episode length, task names")
      .def_readonly("name", &Spec::name)
      .def_readonly("num_envs", &Spec::num_envs)
      .def_readonly("obs_dim", &Spec::obs_dim)
      .def_readonly("act_dim", &Spec::act_dim)
      .def_readonly("n_task", &Spec::n_task)
      .def_readonly("max_episode_steps", &Spec::max_episode_steps)
      .def_readonly("n_stages", &Spec::n_stages)
      .def_readonly("task_names", &Spec::task_names)
      .def_readonly("obs_low", &Spec::obs_low)
      .def_readonly("obs_high", &Spec::obs_high)
      .def_readonly("act_low", &Spec::act_low)
      .def_readonly("act_high", &Spec::act_high)
      .def_readonly("options", &Spec::options)
      .def("__repr__", [](const Spec& s) {
        return "EnvSpec(name='" + s.name + "', num_envs=" + std::to_string(s.num_envs) + ", obs_dim=" +
               std::to_string(s.obs_dim) + ", act_dim=" + std::to_string(s.act_dim) + ", n_task=" + std::to_string(s.n_task) +
               ", max_episode_steps=" + std::to_string(s.max_episode_steps) + ")";
      });

  py::class_<Env, std::shared_ptr<Env>>(m, "Env")
      .def(py::init<const std::string&, int, uint64_t, int, sim::EnvOptions>(), py::arg("name"), py::arg("num_envs"),
           py::arg("seed"), py::arg("threads"), py::arg("options"))
      .def("reset", &Env::reset, py::arg("seed") = py::none())
      .def("step", &Env::step, py::arg("actions"))
      .def("_cxx_loop", &Env::cxx_loop, py::arg("blocks"), py::arg("steps"))
      .def("check_actions", [](const Env& e, const py::handle& a) { e.checked_actions(a, "check_actions"); })
      .def_property_readonly("spec", &Env::spec)
      .def_property_readonly("num_envs", &Env::num_envs)
      .def_property_readonly("threads", &Env::threads)
      .def_property_readonly("seed", &Env::seed)
      .def_property_readonly("obs_dim", [](const Env& e) { return e.env().obs_dim(); })
      .def_property_readonly("act_dim", [](const Env& e) { return e.env().act_dim(); })
      .def_property_readonly("blowup_count", [](const Env& e) { return e.env().blowup_count(); });

  py::class_<Expert>(m, "Expert").def(py::init<std::shared_ptr<Env>>(), py::arg("env")).def("act", &Expert::act);

  m.def("train", &train, py::arg("env"), py::arg("method"), py::arg("preset"), py::arg("sets"), py::arg("out"),
        py::arg("resume"), py::arg("quiet"));
  m.def("env_names", [] {
    std::vector<std::string> names;
    for (const sim::EnvFamily& f : sim::env_families()) names.push_back(f.name);
    return names;
  });
  m.def("omp_max_threads", [] { return omp_get_max_threads(); }, "The process's OpenMP thread count (for tests)");
}
