#include "sim/point/point.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace qmp::sim {

float PointModel::goal_x(int k) const {
  return goal_radius * std::cos(std::numbers::pi_v<float> / 4 + 2 * std::numbers::pi_v<float> * k / n_task);
}
float PointModel::goal_y(int k) const {
  return goal_radius * std::sin(std::numbers::pi_v<float> / 4 + 2 * std::numbers::pi_v<float> * k / n_task);
}

void PointModel::validate() const {
  auto demand = [](bool ok, const char* field, const char* expected) {
    if (!ok) throw std::invalid_argument(std::string("PointModel.") + field + ": expected " + expected);
  };
  demand(n_task >= 1, "n_task", ">= 1");
  demand(max_episode_steps >= 1, "max_episode_steps", ">= 1");
  demand(step_size > 0, "step_size", "> 0");
  demand(goal_radius >= 0 && goal_radius < 1, "goal_radius", "in [0, 1)");
  demand(reach_radius > 0, "reach_radius", "> 0");
  demand(start_half_width >= 0 && start_half_width <= 1, "start_half_width", "in [0, 1]");
}

PointEnv::PointEnv(const PointModel& model, std::vector<int> task_of_instance, uint64_t seed)
    : BatchEnv(BatchSpec{"point", 2, 2, model.n_task, model.max_episode_steps}, std::move(task_of_instance), seed),
      model_(model) {
  model_.validate();
  std::vector<std::string> names;
  for (int k = 0; k < model_.n_task; ++k) names.push_back(fmt::format("goal ({:.2f}, {:.2f})", model_.goal_x(k), model_.goal_y(k)));
  describe(std::move(names), {-1.0f, -1.0f}, {1.0f, 1.0f});  // the square the point lives in
  gx_.resize(n_env());
  gy_.resize(n_env());
  for (int i = 0; i < n_env(); ++i) {
    gx_[i] = model_.goal_x(task_[i]);
    gy_[i] = model_.goal_y(task_[i]);
  }
}

void PointEnv::physics_step(const float* actions) {
  const int n = n_env();
  const float step = model_.step_size, r2 = model_.reach_radius * model_.reach_radius;
  float* p = obs_.data();
  // One lane per instance: SoA over (x, y) pairs, no branches but the clamps.
#pragma omp simd
  for (int i = 0; i < n; ++i) {
    const float ax = std::clamp(actions[2 * i], -1.0f, 1.0f), ay = std::clamp(actions[2 * i + 1], -1.0f, 1.0f);
    const float x = std::clamp(p[2 * i] + step * ax, -1.0f, 1.0f);
    const float y = std::clamp(p[2 * i + 1] + step * ay, -1.0f, 1.0f);
    p[2 * i] = x;
    p[2 * i + 1] = y;
    const float dx = x - gx_[i], dy = y - gy_[i];
    const float d2 = dx * dx + dy * dy;
    const bool reached = d2 < r2;
    reward_[i] = -std::sqrt(d2) + (reached ? model_.success_bonus : 0.0f);
    terminated_[i] = reached;
    success_[i] = reached;
  }
}

void PointEnv::reset_instances(std::span<const uint8_t> mask) {
  const float w = model_.start_half_width;
  for (int i = 0; i < n_env(); ++i) {
    if (!mask[i]) continue;
    float* o = obs_col(i);
    o[0] = rng(i).uniform(-w, w);
    o[1] = rng(i).uniform(-w, w);
  }
}

namespace {
class PointExpert final : public BatchPolicy {
 public:
  void act(const BatchEnv& env, float* actions) override {
    const auto& pe = dynamic_cast<const PointEnv&>(env);
    const PointModel& m = pe.model();
    for (int i = 0; i < env.n_env(); ++i) {
      const int k = env.task_ids()[i];
      actions[2 * i] = std::clamp((m.goal_x(k) - pe.x(i)) / m.step_size, -1.0f, 1.0f);
      actions[2 * i + 1] = std::clamp((m.goal_y(k) - pe.y(i)) / m.step_size, -1.0f, 1.0f);
    }
  }
};

int parse_int(const EnvOptions& opt, const std::string& key, int fallback) {
  auto it = opt.find(key);
  if (it == opt.end()) return fallback;
  size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(it->second, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != it->second.size())
    throw std::invalid_argument("env option point." + key + " = '" + it->second + "': expected an integer");
  return v;
}
}  // namespace

std::unique_ptr<BatchPolicy> make_point_expert(const BatchEnv& env) {
  if (!dynamic_cast<const PointEnv*>(&env)) throw std::invalid_argument("point expert: the env is not a PointEnv");
  return std::make_unique<PointExpert>();
}

EnvFamily point_family() {
  EnvFamily f;
  f.name = "point";
  f.description = "batched 2-D point reaching one goal per task (the learners' built-in test task)";
  f.make = [](int n_env, uint64_t seed, const EnvOptions& opt) -> std::unique_ptr<BatchEnv> {
    for (const auto& [key, value] : opt)
      if (key != "tasks" && key != "max_steps")
        throw std::invalid_argument("unknown env option point." + key + " (expected one of: tasks, max_steps)");
    PointModel m;
    m.n_task = parse_int(opt, "tasks", m.n_task);
    m.max_episode_steps = parse_int(opt, "max_steps", m.max_episode_steps);
    return std::make_unique<PointEnv>(m, round_robin_tasks(n_env, m.n_task), seed);
  };
  f.make_expert = [](const BatchEnv& env) { return make_point_expert(env); };
  return f;
}

}  // namespace qmp::sim
