// `qmp sweep SPEC --out DIR`: runs every cell of a sweep spec as a `qmp train` child process,
// K at a time, and keeps DIR/sweep.json up to date. A cell's state lives in its run directory
// (rl/sweep/sweep.hpp), so the same command after a crash or `kill -9` skips the finished cells
// and resumes the others from their checkpoints; the children die with the sweep.
#include <sys/wait.h>

#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "rl/io/run_dir.hpp"
#include "rl/io/run_lock.hpp"
#include "rl/build_info.hpp"
#include "rl/sweep/sweep.hpp"
#include "rl/timer.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/interrupt.hpp"
#include "tools/qmp/progress.hpp"
#include "tools/qmp/spawn.hpp"


namespace qmp::cli {

namespace {

namespace fs = std::filesystem;
using rl::sweep::Cell;
using rl::sweep::CellState;

struct SweepOptions {
  std::string spec, out, shard;
  int jobs = 0, threads = 1;
  bool quiet = false, plan = false;
};

// What the sweep knows of a cell beyond its directory: attempts this session and the outcome.
struct CellRecord {
  std::string status = "pending";  // pending, running, done, failed, stopped (by a signal; resumable)
  int attempts = 0;
  double wall_s = 0;  // the run's own wall time (summary.json), once done
  std::string error;
  int64_t env_steps = 0;  // the last evaluation's
};

std::pair<int, int> parse_shard(const std::string& s) {
  int i = -1, k = -1;
  char tail = 0;
  if (s.empty()) return {0, 1};
  if (std::sscanf(s.c_str(), "%d/%d%c", &i, &k, &tail) != 2 || k < 1 || i < 0 || i >= k)
    throw std::invalid_argument("--shard '" + s + "': expected i/K with 0 <= i < K, e.g. 0/4");
  return {i, k};
}

// This process's rank among copies of the same sweep started by a launcher (mpirun, srun), from
// the variables they set; {0, 1} when started alone.
std::pair<int, int> launcher_rank() {
  const char* pairs[][2] = {{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"},
                            {"PMIX_RANK", "PMIX_SIZE"},
                            {"PMI_RANK", "PMI_SIZE"},
                            {"SLURM_PROCID", "SLURM_NTASKS"}};
  for (const auto& p : pairs) {
    const char* r = std::getenv(p[0]);
    const char* n = std::getenv(p[1]);
    if (r && n && std::atoi(n) > 0 && std::atoi(r) >= 0 && std::atoi(r) < std::atoi(n)) return {std::atoi(r), std::atoi(n)};
  }
  return {0, 1};
}

// The last "error:" line a cell's trainer wrote to its train.log.
std::string last_error(const std::string& log_path) {
  std::ifstream in(log_path);
  std::string line, err;
  while (std::getline(in, line))
    if (line.find("error: ") != std::string::npos) err = line;
  return err.empty() ? "failed without an error line; see " + log_path : err;
}

class Sweep {
 public:
  Sweep(const SweepOptions& o) : o_(o), spec_(rl::sweep::load_sweep_spec(o.spec)) {
    const auto [shard, shards] = parse_shard(o.shard);
    shard_ = shard;
    shards_ = shards;
    std::vector<Cell> all = rl::sweep::expand(spec_);
    for (size_t k = 0; k < all.size(); ++k)
      if (int(k % size_t(shards)) == shard) cells_.push_back(std::move(all[k]));
    records_.resize(cells_.size());
    std::tie(rank_, ranks_) = launcher_rank();
    jobs_ = o.jobs > 0 ? o.jobs : std::max(1, int(std::thread::hardware_concurrency()) / std::max(1, o.threads));
  }

  int run() {
    rl::io::make_dirs(o_.out);
    start_ = std::chrono::steady_clock::now();
    std::deque<size_t> queue;
    // Seed by seed (rl::sweep::start_order); ranks start at different places in that order, so
    // their claims rarely collide.
    const std::vector<size_t> order = rl::sweep::start_order(cells_);
    const size_t offset = cells_.size() * size_t(rank_) / size_t(ranks_);
    check_cells_match_spec();
    std::vector<int64_t> steps_at_start(cells_.size());
    for (size_t i = 0; i < cells_.size(); ++i) {
      const size_t k = order[(i + offset) % cells_.size()];
      const rl::sweep::CellStatus st = rl::sweep::cell_status(dir_of(k), spec_.env_steps);
      records_[k].env_steps = st.env_steps;
      steps_at_start[k] = st.env_steps;
      if (st.state == CellState::kDone) {
        mark_done(k);
      } else if (st.state == CellState::kRunning) {
        records_[k].status = "running";  // by another sweep (another rank, shard or terminal)
        records_[k].error = "held by another process; left to it";
      } else {
        queue.push_back(k);
      }
    }
    computed_ = rl::sweep::StepsComputed(std::move(steps_at_start));
    recent_rate_.add(0.0, 0.0);
    say(fmt::format("qmp sweep: {} cells ({} done, {} to run), {} at a time, {} thread{} each -> {}{}", cells_.size(),
                    count("done"), queue.size(), jobs_, o_.threads, o_.threads == 1 ? "" : "s", o_.out,
                    ranks_ > 1 ? fmt::format(" (rank {} of {})", rank_, ranks_) : ""));
    write_status();
    auto last_line = std::chrono::steady_clock::now(), last_poll = last_line;
    while (stopping_ ? !running_.empty() : !queue.empty() || !running_.empty() || count("running") > 0) {
      if (!stopping_ && interrupt_count() > 0) {
        stopping_ = true;
        say(fmt::format("qmp sweep: {}: each running cell stops at its next checkpoint and no cell starts (again: "
                        "stop them now; the same command continues)",
                        interrupt_name()));
      }
      // Cells held by other processes: taken over if their holder dies before finishing them.
      if (queue.empty() && std::chrono::steady_clock::now() - last_poll > std::chrono::seconds(1)) {
        last_poll = std::chrono::steady_clock::now();
        poll_held_cells(queue);
      }
      while (!stopping_ && !queue.empty() && int(running_.size()) < jobs_) {
        const size_t k = queue.front();
        queue.pop_front();
        start_cell(k);
      }
      int status = 0;
      const pid_t pid = ::waitpid(-1, &status, WNOHANG);
      if (pid > 0 && running_.count(pid)) {
        const size_t k = running_[pid];
        running_.erase(pid);
        stop_forwarding_to(pid);
        const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
        if (!ok && (interrupt_count() > 0 || (WIFEXITED(status) && is_interrupted_exit_code(WEXITSTATUS(status))))) {
          mark_stopped(k);  // on a request to stop: not a failure, and not an attempt
        } else if (WIFEXITED(status) && WEXITSTATUS(status) == rl::io::kExitRunInUse) {
          records_[k].status = "running";  // another process claimed it first: it is that one's
          records_[k].error = "held by another process; left to it";
          --records_[k].attempts;
        } else {
          finish_cell(k, ok, queue);
        }
        write_status();
        progress_line();
        continue;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (std::chrono::steady_clock::now() - last_line > std::chrono::seconds(10)) {
        last_line = std::chrono::steady_clock::now();
        progress_line();
        write_status();
      }
    }
    poll_held_cells(queue);  // a stop ends the loop early: say what the other processes' cells are now
    write_status();
    const int failed = count("failed"), stopped = count("stopped");
    say(fmt::format("qmp sweep: {} of {} cells done, {} failed{} (status in {})", count("done"), cells_.size(), failed,
                    stopped ? fmt::format(", {} stopped", stopped) : "", status_path()));
    if (stopping_ || stopped > 0)
      throw Interrupted(fmt::format("sweep: stopped by {}: {} of {} cells done, {} stopped{}{}; the same command "
                                    "continues",
                                    stopping_ ? interrupt_name() : "a signal to a cell", count("done"), cells_.size(),
                                    stopped, stopping_ ? fmt::format(", {} not started", count("pending")) : "",
                                    failed ? fmt::format(", {} failed (see {})", failed, status_path()) : ""));
    return failed;
  }

  // --plan: what the same command would do, read off the cell directories (after the check
  // against the spec); nothing is started or written.
  void plan() const {
    check_cells_match_spec();
    int64_t left = 0;
    int cells_in[int(CellState::kDone) + 1] = {};  // by CellState (kDone is its last)
    for (size_t k = 0; k < cells_.size(); ++k) {
      const rl::sweep::CellStatus st = rl::sweep::cell_status(dir_of(k), spec_.env_steps);
      std::string what;
      switch (st.state) {
        case CellState::kDone: what = "done"; break;
        case CellState::kRunning:
          what = fmt::format("running (held by another process; last evaluation at {})", st.env_steps);
          break;
        case CellState::kPending: what = "new"; break;
        case CellState::kInterrupted:
          what = st.finished ? fmt::format("extend from {}", st.env_steps)
                             : fmt::format("resume (last evaluation at {})", st.env_steps);
          break;
      }
      ++cells_in[int(st.state)];
      left += spec_.env_steps - std::min(st.env_steps, spec_.env_steps);
      std::printf("%-48s %s\n", cells_[k].dir.c_str(), what.c_str());
    }
    std::printf("qmp sweep --plan: %zu cells to %s env steps: %d done, %d to continue, %d new, %d running elsewhere; "
                "about %s env steps left (a resumed cell starts again from its last checkpoint)\n",
                cells_.size(), std::to_string(spec_.env_steps).c_str(), cells_in[int(CellState::kDone)],
                cells_in[int(CellState::kInterrupted)], cells_in[int(CellState::kPending)],
                cells_in[int(CellState::kRunning)], std::to_string(left).c_str());
  }

 private:
  std::string dir_of(size_t k) const { return o_.out + "/" + cells_[k].dir; }

  // A sweep continues each cell's run as it was started, so a cell whose config.toml says other
  // than the spec (an edited spec, a run copied in) would silently not be the spec's run: refused
  // before anything starts, naming the first such cell and field.
  void check_cells_match_spec() const {
    int mismatched = 0;
    std::string first;
    for (size_t k = 0; k < cells_.size(); ++k) {
      const rl::ConfigDifference d = rl::sweep::cell_config_difference(cells_[k], dir_of(k));
      if (d.key.empty()) continue;
      if (mismatched++ == 0)
        first = fmt::format("{}/config.toml has {} = {}, the spec gives {}", dir_of(k), d.key, d.first, d.second);
    }
    if (mismatched == 0) return;
    throw std::invalid_argument(fmt::format(
        "{}: {} of {} cells in {} were started with another config than this spec gives them ({}{}); a sweep "
        "continues runs as they were started: restore the spec, or give a new --out",
        o_.spec, mismatched, cells_.size(), o_.out, first,
        mismatched > 1 ? fmt::format("; {} more", mismatched - 1) : ""));
  }

  // Cells marked running by other processes, read again from their directories: done, still
  // held, or free again (then pending, and queued).
  void poll_held_cells(std::deque<size_t>& queue) {
    for (size_t k = 0; k < cells_.size(); ++k) {
      if (records_[k].status != "running" || running_by_me(k)) continue;
      const rl::sweep::CellStatus st = rl::sweep::cell_status(dir_of(k), spec_.env_steps);
      if (st.state == CellState::kDone) {
        mark_done(k);
      } else if (st.state != CellState::kRunning) {
        records_[k].status = "pending";
        records_[k].error.clear();
        records_[k].env_steps = st.env_steps;
        queue.push_back(k);
      }
    }
  }

  int count(const std::string& status) const {
    int n = 0;
    for (const CellRecord& r : records_) n += r.status == status;
    return n;
  }

  void say(const std::string& line) const {
    if (o_.quiet) return;
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  }

  void mark_done(size_t k) {
    CellRecord& r = records_[k];
    r.status = "done";
    r.error.clear();
    r.env_steps = rl::sweep::last_evaluation_steps(dir_of(k));
    try {
      r.wall_s = nlohmann::json::parse(rl::io::read_file(dir_of(k) + "/summary.json")).value("wall_s", 0.0);
    } catch (const std::exception&) {
    }
  }

  void mark_stopped(size_t k) {
    CellRecord& r = records_[k];
    r.status = "stopped";
    --r.attempts;
    r.env_steps = rl::sweep::last_evaluation_steps(dir_of(k));
    r.error = fmt::format("stopped by {} (its train.log says where it can continue from)",
                          interrupt_count() > 0 ? interrupt_name() : "a signal");
    say(fmt::format("qmp sweep: {} stopped at {} env steps", cells_[k].dir, r.env_steps));
  }

  void start_cell(size_t k) {
    const Cell& c = cells_[k];
    const std::string dir = dir_of(k);
    rl::io::make_dirs(dir);
    const rl::sweep::CellStatus st = rl::sweep::cell_status(dir, spec_.env_steps);
    std::vector<std::string> args = {"qmp", "train"};
    if (st.state == CellState::kPending) {
      args.insert(args.end(), {"--env", c.env, "--method", c.method, "--seed", std::to_string(c.seed)});
      if (!spec_.preset.empty()) args.insert(args.end(), {"--preset", spec_.preset});
      for (const std::string& s : c.sets) args.insert(args.end(), {"--set", s});
    } else {
      args.push_back("--resume");  // interrupted, failed once, or a finished run whose budget grew
    }
    args.insert(args.end(), {"--env-steps", std::to_string(spec_.env_steps), "--threads", std::to_string(o_.threads),
                             "--out", dir, "--plain"});
    const pid_t pid = spawn_self(args, dir + "/train.log", /*append=*/true);
    forward_interrupts_to(pid);
    running_[pid] = k;
    records_[k].status = "running";
    ++records_[k].attempts;
    write_status();
  }

  void finish_cell(size_t k, bool ok, std::deque<size_t>& queue) {
    CellRecord& r = records_[k];
    const std::string dir = dir_of(k);
    if (ok && rl::sweep::cell_status(dir, spec_.env_steps).state == CellState::kDone) {
      mark_done(k);
      return;
    }
    r.error = ok ? "exited without finishing its budget" : last_error(dir + "/train.log");
    if (r.attempts < 2) {
      r.status = "pending";
      queue.push_back(k);  // once more, resuming from whatever it left
      say(fmt::format("qmp sweep: {} failed ({}); retrying once", cells_[k].dir, r.error));
    } else {
      r.status = "failed";
      say(fmt::format("qmp sweep: {} FAILED twice: {}", cells_[k].dir, r.error));
    }
  }

  void progress_line() {
    if (o_.quiet) return;
    int64_t steps = 0;
    std::string names;
    // Every unfinished cell is read again, whoever runs it, so the rate and the ETA are the
    // whole sweep's: with two copies, each would otherwise see half the rate and all the work.
    for (size_t k = 0; k < cells_.size(); ++k) {
      if (records_[k].status != "done") records_[k].env_steps = rl::sweep::last_evaluation_steps(dir_of(k));
      if (records_[k].status == "running" && running_by_me(k)) names += (names.empty() ? "" : ", ") + cells_[k].dir;
      steps += std::min(records_[k].env_steps, spec_.env_steps);
      computed_.observe(k, records_[k].env_steps);
    }
    recent_rate_.add(std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(),
                     double(computed_.total()));
    const double rate = recent_rate_.per_second();
    const double left = double(spec_.env_steps) * double(cells_.size()) - double(steps);
    if (stopping_)  // the cells run on to their checkpoints; no ETA for the whole sweep
      return say(fmt::format("qmp sweep: {}/{} done, {} failed, stopping at their next checkpoints: {}", count("done"),
                             cells_.size(), count("failed"), names.empty() ? "none" : names));
    say(fmt::format("qmp sweep: {}/{} done, {} failed, running: {}; {:.0f} env steps/s, ETA {}", count("done"),
                    cells_.size(), count("failed"), names.empty() ? "none" : names, rate,
                    rate > 0 ? duration(left / rate) : "?"));
  }

  bool running_by_me(size_t k) const {
    for (const auto& [pid, cell] : running_)
      if (cell == k) return true;
    return false;
  }

  void write_status() const {
    nlohmann::json j;
    j["spec"] = o_.spec;
    j["commit"] = rl::build_commit();
    j["host"] = rl::io::host_name();
    j["updated"] = rl::io::utc_now();
    j["env_steps"] = spec_.env_steps;
    j["shard"] = o_.shard.empty() ? "0/1" : o_.shard;
    j["rank"] = fmt::format("{}/{}", rank_, ranks_);
    j["cells"] = nlohmann::json::array();
    for (size_t k = 0; k < cells_.size(); ++k) {
      const Cell& c = cells_[k];
      const CellRecord& r = records_[k];
      nlohmann::json cj = {{"id", c.id},         {"env", c.env},           {"method", c.method},
                           {"seed", c.seed},     {"point", c.point},       {"dir", c.dir},
                           {"status", r.status}, {"attempts", r.attempts}, {"env_steps", r.env_steps}};
      if (r.status == "done") cj["wall_s"] = r.wall_s;
      if (!r.error.empty()) cj["error"] = r.error;
      j["cells"].push_back(std::move(cj));
    }
    rl::io::write_atomic(status_path(), j.dump(2) + "\n");
  }

  // A sweep started alone, or rank 0, writes sweep.json; other ranks and shards their own view
  // beside it.
  std::string status_path() const {
    if (shards_ > 1) return o_.out + fmt::format("/sweep.shard{}.json", shard_);
    return o_.out + (rank_ == 0 ? "/sweep.json" : fmt::format("/sweep.rank{}.json", rank_));
  }

  SweepOptions o_;
  rl::sweep::SweepSpec spec_;
  std::vector<Cell> cells_;
  std::vector<CellRecord> records_;
  std::map<pid_t, size_t> running_;
  int jobs_ = 1, rank_ = 0, ranks_ = 1, shard_ = 0, shards_ = 1;
  bool stopping_ = false;  // a SIGINT/SIGTERM came: the running cells stop at their checkpoints
  rl::sweep::StepsComputed computed_{{}};
  rl::RecentRate recent_rate_{600.0};  // env steps/s over the last 10 minutes, for the ETA
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

void add_sweep_command(CLI::App& app) {
  auto o = std::make_shared<SweepOptions>();
  CLI::App* c = app.add_subcommand("sweep", "run a grid of runs (envs x methods x grid x seeds) from a TOML spec, resumably");
  c->add_option("spec", o->spec, "sweep spec (TOML: envs, methods, seeds, env_steps, preset, [set], [grid])")->required();
  c->add_option("--out", o->out, "sweep directory: one run directory per cell, and sweep.json")->required()->check(non_empty());
  c->add_option("--jobs", o->jobs, "cells at a time (default: cores / --threads)")->check(CLI::Range(0, 4096));
  c->add_option("--threads", o->threads, "threads per cell (default 1)")->check(CLI::Range(1, 1024));
  c->add_option("--shard", o->shard, "i/K: run only every K-th cell from the i-th (for job arrays)");
  c->add_flag("--quiet", o->quiet, "no progress output");
  c->add_flag("--plan", o->plan,
              "print each cell's state and the env steps left, after checking the cells against the spec; run nothing");
  c->callback([o] {
    if (o->plan) return Sweep(*o).plan();
    install_interrupt_handlers();
    const int failed = Sweep(*o).run();
    if (failed) throw std::runtime_error(std::to_string(failed) + " cell(s) failed twice; their errors are in " + o->out +
                                         "/sweep.json");
  });
}

}  // namespace qmp::cli
