// The maze against D4RL's maze2d in MuJoCo (issue 16): the same start states and the same
// action sequences stepped in our Box2D maze (built-in file, D4RL's frame) and in MuJoCo on
// D4RL's point_maze MJCF with D4RL's per-step velocity clip (sim/maze/maze_d4rl.hpp).
//
//   free flight              position within 1e-4 over 100 steps
//   head-on hit, slide,      rebound speed, rest gap, slide path: tolerances at each test
//   corner hit
//   100 random episodes      final positions and cells visited: two-sample KS, not rejected at 1%
//   expert, noisy expert     mean steps to the goal within 5%
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/rng.hpp"
#include "sim/maze/maze_d4rl.hpp"
#include "sim/maze/maze_env.hpp"
#include "sim/registry.hpp"

namespace qmp::sim {
namespace {

struct State {
  double x, y, vx, vy;
};

// ---- the two engines behind one step(state, action) ----

// D4RL: one mjData, state swapped in, qvel clipped, ctrl set, mj_step.
class D4rlMaze {
 public:
  explicit D4rlMaze(const MazeModel& layout) {
    const std::string xml = d4rl::maze_xml(layout);
    auto vfs = std::make_unique<mjVFS>();  // large (file table): keep it off the stack
    mj_defaultVFS(vfs.get());
    if (mj_makeEmptyFileVFS(vfs.get(), "maze.xml", static_cast<int>(xml.size())) != 0) throw std::runtime_error("VFS full");
    std::memcpy(vfs->filedata[mj_findFileVFS(vfs.get(), "maze.xml")], xml.data(), xml.size());
    char err[1000] = "";
    model_ = mj_loadXML("maze.xml", vfs.get(), err, sizeof err);
    mj_deleteVFS(vfs.get());
    if (!model_) throw std::runtime_error(std::string("mj_loadXML: ") + err);
    data_ = mj_makeData(model_);
  }
  ~D4rlMaze() {
    mj_deleteData(data_);
    mj_deleteModel(model_);
  }
  D4rlMaze(const D4rlMaze&) = delete;
  D4rlMaze& operator=(const D4rlMaze&) = delete;

  State step(const State& s, float ax, float ay) {
    data_->qpos[0] = s.x;
    data_->qpos[1] = s.y;
    data_->qvel[0] = std::clamp(s.vx, -d4rl::kMaxVelocity, d4rl::kMaxVelocity);
    data_->qvel[1] = std::clamp(s.vy, -d4rl::kMaxVelocity, d4rl::kMaxVelocity);
    data_->ctrl[0] = ax;
    data_->ctrl[1] = ay;
    mj_step(model_, data_);
    return {data_->qpos[0], data_->qpos[1], data_->qvel[0], data_->qvel[1]};
  }

 private:
  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
};

// Ours: n instances of the env on the built-in model with no reset noise; states are set by
// hand, and a terminal or truncated step is read from final_obs.
class OurMaze {
 public:
  OurMaze(std::shared_ptr<const MazeModel> model, int n)
      : env_(model, round_robin_tasks(n, model->n_task()), 1) {
    env_.reset_all();
  }
  MazeEnv& env() { return env_; }
  void set(int i, const State& s) {
    env_.set_instance_state(i, static_cast<float>(s.x), static_cast<float>(s.y), static_cast<float>(s.vx),
                            static_cast<float>(s.vy));
  }
  State get(int i) const {
    const float* o = env_.final_obs() + kMazeObsDim * static_cast<size_t>(i);
    return {o[0], o[1], o[2], o[3]};
  }
  void step(const float* actions) { env_.step(actions); }

 private:
  MazeEnv env_;
};

std::shared_ptr<const MazeModel> d4rl_model() {
  auto m = builtin_maze_model();
  EXPECT_FLOAT_EQ(m->frame_offset, kD4rlFrameOffset) << "the built-in maze is in D4RL's frame";
  return m;
}

// Both engines from one state through one action sequence; returns both trajectories.
struct Trajectories {
  std::vector<State> ours, d4rl;
};
Trajectories run_both(const State& s0, const std::vector<float>& actions, std::shared_ptr<const MazeModel> model = nullptr) {
  if (!model) model = d4rl_model();
  static D4rlMaze mj(*d4rl_model());  // the same walls for every wall model of ours: load once
  OurMaze box(model, 1);
  box.set(0, s0);
  Trajectories t;
  State s = s0;
  for (size_t k = 0; k + 1 < actions.size(); k += 2) {
    box.step(&actions[k]);
    t.ours.push_back(box.get(0));
    s = mj.step(s, actions[k], actions[k + 1]);
    t.d4rl.push_back(s);
  }
  return t;
}

std::vector<float> constant_actions(int steps, float ax, float ay) {
  std::vector<float> a;
  for (int k = 0; k < steps; ++k) {
    a.push_back(ax);
    a.push_back(ay);
  }
  return a;
}

// ---- free flight ----

TEST(MazeD4rl, FreeFlightMatchesWithin1e4) {
  // Cell (3, 3) of LARGE_MAZE: row 3 is free from col 1 to col 6. Small actions stay clear of walls.
  std::vector<float> a;
  kernels::RngStream rng(3, 1);
  for (int k = 0; k < 100; ++k) {
    a.push_back(0.3f * (2.0f * rng.uniform() - 1.0f));
    a.push_back(k < 50 ? 0.2f : -0.2f);
  }
  const Trajectories t = run_both({3.0, 3.5, 0.0, 0.0}, a);
  double worst_p = 0.0, worst_v = 0.0;
  for (size_t k = 0; k < t.ours.size(); ++k) {
    worst_p = std::max({worst_p, std::abs(t.ours[k].x - t.d4rl[k].x), std::abs(t.ours[k].y - t.d4rl[k].y)});
    worst_v = std::max({worst_v, std::abs(t.ours[k].vx - t.d4rl[k].vx), std::abs(t.ours[k].vy - t.d4rl[k].vy)});
  }
  std::printf("[d4rl] free flight, 100 steps: max |dp| %.2e, max |dv| %.2e\n", worst_p, worst_v);
  EXPECT_LT(worst_p, 1e-4);
  EXPECT_LT(worst_v, 1e-4);
}

// ---- walls ----

// Row 3 of LARGE_MAZE is free from col 1 to col 6 and wall cell (3, 7) ends it: its face is at
// y = 7 - 0.2 - 0.5 = 6.3, so the disc (radius 0.1) touches it at y = 6.2.
constexpr double kWallTouchY = 6.2;

// Rebound speed: the outward speed 5 steps after the velocity first turns back.
double rebound_speed(const std::vector<State>& s) {
  for (size_t k = 0; k + 5 < s.size(); ++k)
    if (s[k].vy < 0.0) return -s[k + 5].vy;
  return 0.0;
}

// Head-on hits with zero action at arrival speeds 0.7-4.6 m/s, each from 5 start phases so
// that the arrival step lands at depths from 0 to one step's travel (D4RL's rebound grows
// with it: restitution 0.006-0.26).
// The wall models tried (docs/ENVIRONMENTS.md "Walls against D4RL"): the built-in file's soft
// contact, Box2D's rigid contact (the walls before issue 16), and one constant restitution
// (D4RL's mean) on the same inset box. Only the first is held to the tolerances.
struct WallModel {
  const char* name;
  std::shared_ptr<const MazeModel> model;
};
std::vector<WallModel> wall_models() {
  auto soft = d4rl_model();
  MazeModel rigid = *soft, constant = *soft;
  const MazePhysics box2d;  // the code's defaults: Box2D's own contact
  for (MazeModel* m : {&rigid, &constant}) {
    m->physics.wall_restitution = box2d.wall_restitution;
    m->physics.restitution_threshold = box2d.restitution_threshold;
    m->physics.wall_inset = box2d.wall_inset;
    m->physics.wall_margin = box2d.wall_margin;
    m->physics.wall_depth_rebound = box2d.wall_depth_rebound;
  }
  constant.physics.wall_restitution = 0.13f;
  constant.physics.restitution_threshold = 0.0f;
  constant.physics.wall_inset = soft->physics.wall_inset;
  return {{"soft contact (built-in)", soft},
          {"Box2D rigid (before)", std::make_shared<const MazeModel>(rigid)},
          {"constant restitution 0.13", std::make_shared<const MazeModel>(constant)}};
}

// Head-on hits with zero action at arrival speeds 0.7-4.6 m/s, each from 5 start phases so
// that the arrival step lands at depths from 0 to one step's travel (D4RL's rebound grows
// with it: restitution 0.005-0.25).
TEST(MazeD4rl, HeadOnHitReboundsLikeD4rl) {
  for (const WallModel& wm : wall_models()) {
    double worst_v = 0.0, worst_p = 0.0, sum_e_ours = 0.0, sum_e_d4rl = 0.0, min_e = 1.0, max_e = 0.0;
    int hits = 0;
    for (double v : {1.0, 2.0, 3.0, 4.0, 4.9}) {
      for (double y0 : {5.0, 5.01, 5.02, 5.03, 5.04}) {
        const Trajectories t = run_both({3.0, y0, 0.0, v}, constant_actions(150, 0.0f, 0.0f), wm.model);
        const double vo = rebound_speed(t.ours), vd = rebound_speed(t.d4rl);
        double arrival = 0.0;
        for (const State& s : t.d4rl) arrival = std::max(arrival, s.vy);
        worst_v = std::max(worst_v, std::abs(vo - vd));
        worst_p = std::max(worst_p, std::abs(t.ours.back().y - t.d4rl.back().y));
        sum_e_ours += vo / arrival;
        sum_e_d4rl += vd / arrival;
        min_e = std::min(min_e, vd / arrival);
        max_e = std::max(max_e, vd / arrival);
        ++hits;
      }
    }
    std::printf("[d4rl] head-on, %d hits, %s: D4RL restitution %.3f-%.3f (mean %.3f), ours mean %.3f; max |rebound "
                "speed diff| %.3f m/s; max |y diff| 1.5 s later %.1f mm\n",
                hits, wm.name, min_e, max_e, sum_e_d4rl / hits, sum_e_ours / hits, worst_v, 1000 * worst_p);
    if (wm.model != d4rl_model()) continue;
    EXPECT_LT(worst_v, 0.04);  // m/s
    EXPECT_LT(worst_p, 0.03);  // m, after 1.5 s of travel back
    EXPECT_NEAR(sum_e_ours / hits, sum_e_d4rl / hits, 0.01);
  }
}

// Pushed against a wall, D4RL's disc rests 1.5 (full push) to 2 mm (light push) off it.
TEST(MazeD4rl, RestGapUnderAPushMatches) {
  for (const WallModel& wm : wall_models()) {
    double worst = 0.0, lo = 1.0, hi = -1.0;
    for (float push : {0.01f, 0.1f, 0.5f, 1.0f}) {
      for (double v0 : {0.05, 0.2, 0.5}) {
        const Trajectories t = run_both({3.0, 6.15, 0.0, v0}, constant_actions(400, 0.0f, push), wm.model);
        const double gap_ours = kWallTouchY - t.ours.back().y, gap_d4rl = kWallTouchY - t.d4rl.back().y;
        worst = std::max(worst, std::abs(gap_ours - gap_d4rl));
        lo = std::min(lo, gap_ours);
        hi = std::max(hi, gap_ours);
      }
    }
    std::printf("[d4rl] rest gap under a push of 0.01-1, %s: ours %.2f-%.2f mm, max |ours - D4RL| %.2f mm\n", wm.name,
                1000 * lo, 1000 * hi, 1000 * worst);
    if (wm.model != d4rl_model()) continue;
    EXPECT_GT(lo, 0.0) << "the disc rests outside the wall";
    EXPECT_LT(worst, 0.0005);  // m
  }
}

// Pressed into the long wall below row 3 (cells (4, 2)-(4, 5), separate boxes in D4RL, one
// merged box in ours) while accelerating along it: frictionless in both, so the slide is free flight but for
// D4RL's seams.
TEST(MazeD4rl, SlideAlongAWallMatches) {
  const Trajectories t = run_both({3.1, 1.8, 0.5, 0.0}, constant_actions(70, 0.3f, 0.2f));
  double worst_along = 0.0, worst_gap = 0.0;
  for (size_t k = 0; k < t.ours.size(); ++k) {
    worst_along = std::max(worst_along, std::abs(t.ours[k].y - t.d4rl[k].y));
    if (k >= 20) worst_gap = std::max(worst_gap, std::abs(t.ours[k].x - t.d4rl[k].x));  // after the first bounce
  }
  std::printf("[d4rl] slide, 70 steps to y = %.2f: max |along diff| %.2e m, max |gap diff| %.2f mm (after step 20)\n",
              t.d4rl.back().y, worst_along, 1000 * worst_gap);
  // D4RL's per-cell boxes deflect the disc by about a millimetre at each seam; our merged box has none.
  EXPECT_LT(worst_along, 0.002);
  EXPECT_LT(worst_gap, 0.002);
}

// Diagonally into the top-left corner of cell (1, 1) (walls (0, 1) and (1, 0)): two contacts at once.
TEST(MazeD4rl, CornerHitMatches) {
  double worst = 0.0;
  for (double speed : {1.5, 3.0, 4.5}) {
    const Trajectories t = run_both({1.0, 1.5, -speed, -speed}, constant_actions(120, 0.0f, 0.0f));
    double w = 0.0;
    for (size_t k = 0; k < t.ours.size(); ++k)
      w = std::max({w, std::abs(t.ours[k].x - t.d4rl[k].x), std::abs(t.ours[k].y - t.d4rl[k].y)});
    std::printf("[d4rl] corner at %.1f m/s per axis: max |position diff| %.1f mm over 120 steps, end (%.3f, %.3f) vs "
                "(%.3f, %.3f)\n", speed, 1000 * w, t.ours.back().x, t.ours.back().y, t.d4rl.back().x, t.d4rl.back().y);
    worst = std::max(worst, w);
  }
  EXPECT_LT(worst, 0.03);  // m
}

// ---- many episodes ----

// Two-sample Kolmogorov-Smirnov: the p-value of max |F_a - F_b| (asymptotic, with the
// small-sample correction of Stephens 1970).
double ks_p_value(std::vector<double> a, std::vector<double> b) {
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  double d = 0.0;
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const double x = std::min(a[i], b[j]);
    while (i < a.size() && a[i] <= x) ++i;
    while (j < b.size() && b[j] <= x) ++j;
    d = std::max(d, std::abs(i / na - j / nb));
  }
  const double ne = std::sqrt(na * nb / (na + nb));
  const double lambda = (ne + 0.12 + 0.11 / ne) * d;
  double p = 0.0;
  for (int k = 1; k <= 100; ++k) p += 2.0 * ((k % 2) ? 1.0 : -1.0) * std::exp(-2.0 * k * k * lambda * lambda);
  return std::clamp(p, 0.0, 1.0);
}

// One start state per instance: its task's start with the env's reset noise, drawn once.
std::vector<State> start_states(const MazeModel& m, int n, uint64_t seed) {
  kernels::RngStream rng(seed, 7);
  const MazePhysics& p = m.physics;
  std::vector<State> s(n);
  for (int i = 0; i < n; ++i) {
    const MazeTask& t = m.tasks[i % m.n_task()];
    s[i] = {t.start.row + p.reset_position_noise * (2.0 * rng.uniform() - 1.0),
            t.start.col + p.reset_position_noise * (2.0 * rng.uniform() - 1.0), 0.0, 0.0};
  }
  return s;
}

// 100 episodes of 600 steps of uniform random actions from the same starts, in both engines.
// Trajectories diverge (chaos at the walls), so they are compared as distributions: final x,
// final y and the number of cells visited, each a two-sample KS test that must not reject at
// 1%. Reported too: the share of episodes whose cell sequence is the same in both engines.
TEST(MazeD4rl, RandomEpisodesAgreeInDistribution) {
  constexpr int kEpisodes = 100;
  auto d4rl_walls = d4rl_model();
  const int steps = d4rl_walls->physics.max_episode_steps;
  const std::vector<State> starts = start_states(*d4rl_walls, kEpisodes, 11);
  std::vector<float> actions(2 * static_cast<size_t>(kEpisodes) * steps);
  kernels::fill_uniform(actions.data(), actions.size(), -1.0f, 1.0f, 12, 1, 0);
  auto act = [&](int t, int i) { return &actions[2 * (static_cast<size_t>(t) * kEpisodes + i)]; };

  struct Episodes {
    std::vector<double> x, y, cells;
    std::vector<std::vector<std::pair<int, int>>> sequence;  // cells in order of entry
  };
  auto enter = [](std::vector<std::pair<int, int>>& seq, MazeCell c) {
    if (seq.empty() || seq.back() != std::pair{c.row, c.col}) seq.push_back({c.row, c.col});
  };
  auto count_cells = [](const std::vector<std::pair<int, int>>& seq) {
    return static_cast<double>(std::set<std::pair<int, int>>(seq.begin(), seq.end()).size());
  };
  // D4RL: one episode at a time.
  Episodes d4rl;
  D4rlMaze mj(*d4rl_walls);
  for (int i = 0; i < kEpisodes; ++i) {
    State s = starts[i];
    std::vector<std::pair<int, int>> seq;
    for (int t = 0; t < steps; ++t) {
      s = mj.step(s, act(t, i)[0], act(t, i)[1]);
      enter(seq, d4rl_walls->cell_of(static_cast<float>(s.x), static_cast<float>(s.y)));
    }
    d4rl.x.push_back(s.x);
    d4rl.y.push_back(s.y);
    d4rl.cells.push_back(count_cells(seq));
    d4rl.sequence.push_back(seq);
  }
  for (const WallModel& wm : wall_models()) {
    // Ours: all episodes as one batch; the 600th step truncates, final_obs holds its state.
    Episodes ours;
    ours.sequence.resize(kEpisodes);
    OurMaze box(wm.model, kEpisodes);
    for (int i = 0; i < kEpisodes; ++i) box.set(i, starts[i]);
    for (int t = 0; t < steps; ++t) {
      box.step(act(t, 0));
      for (int i = 0; i < kEpisodes; ++i) {
        const State s = box.get(i);
        enter(ours.sequence[i], wm.model->cell_of(static_cast<float>(s.x), static_cast<float>(s.y)));
        if (t + 1 == steps) {
          ours.x.push_back(s.x);
          ours.y.push_back(s.y);
        }
      }
    }
    int same = 0;
    for (int i = 0; i < kEpisodes; ++i) {
      ours.cells.push_back(count_cells(ours.sequence[i]));
      same += ours.sequence[i] == d4rl.sequence[i];
    }
    const double p_x = ks_p_value(ours.x, d4rl.x), p_y = ks_p_value(ours.y, d4rl.y);
    const double p_c = ks_p_value(ours.cells, d4rl.cells);
    std::printf("[d4rl] %d random episodes, %s: KS p-values final x %.3f, final y %.3f, cells visited %.3f; same cell "
                "sequence as D4RL in %d%%\n", kEpisodes, wm.name, p_x, p_y, p_c, 100 * same / kEpisodes);
    if (wm.model != d4rl_walls) continue;
    EXPECT_GT(p_x, 0.01);
    EXPECT_GT(p_y, 0.01);
    EXPECT_GT(p_c, 0.01);
  }
}

// Mean steps to the goal of the scripted expert, without and with heavy action noise, over
// the same starts and noise in both engines. The expert reads each engine's own state.
double mean_steps_to_goal(bool in_d4rl, float noise_sd) {
  constexpr int kEpisodes = 100;
  auto model = d4rl_model();
  const int steps = model->physics.max_episode_steps;
  const std::vector<State> starts = start_states(*model, kEpisodes, 21);
  OurMaze box(model, kEpisodes);  // ours; for D4RL, only the expert's view of its states
  for (int i = 0; i < kEpisodes; ++i) box.set(i, starts[i]);
  std::unique_ptr<BatchPolicy> expert = make_maze_expert(box.env());
  D4rlMaze mj(*model);
  std::vector<State> s = starts;
  std::vector<int> done_at(kEpisodes, steps);
  std::vector<float> a(2 * kEpisodes);
  kernels::RngStream rng(22, 3);
  for (int t = 0; t < steps; ++t) {
    if (in_d4rl)
      for (int i = 0; i < kEpisodes; ++i) box.set(i, s[i]);
    expert->act(box.env(), a.data());
    for (float& v : a) v += noise_sd * rng.normal();
    if (in_d4rl) {
      for (int i = 0; i < kEpisodes; ++i) {
        if (done_at[i] < steps) continue;
        s[i] = mj.step(s[i], a[2 * i], a[2 * i + 1]);
        const MazeTask& task = model->tasks[box.env().task_ids()[i]];
        if (std::hypot(s[i].x - task.goal.row, s[i].y - task.goal.col) <= model->physics.goal_radius) done_at[i] = t + 1;
      }
    } else {
      box.step(a.data());
      for (int i = 0; i < kEpisodes; ++i)
        if (done_at[i] == steps && box.env().terminated()[i]) done_at[i] = t + 1;
    }
  }
  double sum = 0.0;
  for (int d : done_at) sum += d;
  return sum / kEpisodes;
}

TEST(MazeD4rl, ExpertStepsToTheGoalMatchWithin5Percent) {
  for (float noise : {0.0f, 1.0f}) {
    const double ours = mean_steps_to_goal(false, noise), d4rl = mean_steps_to_goal(true, noise);
    std::printf("[d4rl] expert, action noise sd %.1f: mean steps to the goal ours %.1f, D4RL %.1f (%+.2f%%)\n", noise,
                ours, d4rl, 100.0 * (ours / d4rl - 1.0));
    EXPECT_NEAR(ours / d4rl, 1.0, 0.05) << "noise " << noise;
  }
}

}  // namespace
}  // namespace qmp::sim
