#include "sim/reacher/reacher.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "kernels/articulated/reference.hpp"
#include "sim/io/data_path.hpp"
#include "sim/mjcf/mjcf.hpp"

namespace qmp::sim::reacher {

namespace {
BatchSpec reacher_spec(const ReacherConfig& cfg, const kernels::ArticulatedModel& m) {
  return BatchSpec{"reacher", m.nq() + m.nv() + kStages + (cfg.obs_hand ? 3 : 0), m.nu, kReacherTasks, cfg.max_episode_steps,
                   kStages};
}

kernels::ArticulatedModel load_arm(const ReacherConfig& cfg) {
  const std::string path = cfg.model_path.empty() ? io::data_path("models/arm6.xml") : cfg.model_path;
  kernels::ArticulatedModel m = mjcf::load_mjcf_file(path);
  if (m.nq() != 6 || m.nu != 6) throw std::invalid_argument("reacher: " + path + " must have 6 joints and 6 motors");
  return m;
}
}  // namespace

ReacherEnv::ReacherEnv(ReacherConfig config, std::vector<int> task_of_instance, uint64_t seed)
    : ArticulatedEnv(load_arm(config), [&](const kernels::ArticulatedModel& m) { return reacher_spec(config, m); },
                     config.frame_skip, std::move(task_of_instance), seed),
      cfg_(std::move(config)) {
  set_drives(articulated::one_action_per_actuator(engine_.model().nu));
  hand_site_ = engine_.model().site_id(cfg_.hand_site);
  const int n = n_env();
  stage_.assign(n, 0);
  stay_count_.assign(n, 0);
  stay_target_.assign(n, {0, 0, 0});
  std::vector<std::string> names;
  for (int k = 0; k < kReacherTasks; ++k) {
    std::string name = fmt::format("T{}", k);
    if (k == cfg_.stay_task) name += ": stay at the start";
    else if (k < static_cast<int>(cfg_.task_subgoals.size()))
      name += fmt::format(": subgoals {}-{}-{}{}", cfg_.task_subgoals[k][0], cfg_.task_subgoals[k][1],
                          cfg_.task_subgoals[k][2], cfg_.rewards[k].distance == 0.0f ? ", sparse" : "");
    names.push_back(std::move(name));
  }
  describe(std::move(names));
}

std::array<float, 3> ReacherEnv::target(int i) const {
  const int t = task_[i];
  if (t == cfg_.stay_task) return stay_target_[i];
  return cfg_.subgoals[cfg_.task_subgoals[t][std::min(stage_[i], kStages - 1)]];
}

void ReacherEnv::write_obs(int i) {
  float* o = obs_col(i);
  const size_t np = data_.n_pad;
  int k = 0;
  for (int j = 0; j < data_.nq; ++j) o[k++] = data_.qpos_[j * np + i];
  for (int j = 0; j < data_.nv; ++j) o[k++] = data_.qvel_[j * np + i];
  for (int s = 0; s < kStages; ++s) o[k++] = (std::min(stage_[i], kStages - 1) == s) ? 1.0f : 0.0f;
  if (cfg_.obs_hand) {
    const auto h = hand(i);
    for (int c = 0; c < 3; ++c) o[k++] = h[c];
  }
}

void ReacherEnv::score_step(const float* /*actions*/, int first, int end) {
  const int nu = data_.nu;
  const size_t np = data_.n_pad;
  // Rewards, stage logic, observations; the control cost reads the clipped actions in ctrl.
  for (int i = first; i < end; ++i) {
    const int t = task_[i];
    const auto h = hand(i), g = target(i);
    const float d = std::sqrt((h[0] - g[0]) * (h[0] - g[0]) + (h[1] - g[1]) * (h[1] - g[1]) + (h[2] - g[2]) * (h[2] - g[2]));
    const bool hit = d <= cfg_.success_radius;
    const int stage_before = stage_[i];
    if (t == cfg_.stay_task) {
      stay_count_[i] += hit;
      stage_[i] = std::min(kStages, stay_count_[i] / cfg_.stay_steps_per_stage);
    } else if (hit) {
      stage_[i] = std::min(kStages, stage_[i] + 1);
    }
    const TaskReward& w = cfg_.rewards[t];
    float r = -w.distance * d - w.time * static_cast<float>(kStages - stage_[i]) + w.shift;
    if (stage_[i] > stage_before) r += w.subgoal;
    float a2 = 0, mv = 0, ma = 0;
    for (int k = 0; k < nu; ++k) a2 += data_.ctrl_[k * np + i] * data_.ctrl_[k * np + i];
    for (int j = 0; j < data_.nv; ++j) {
      mv += std::abs(data_.qvel_[j * np + i]);
      ma += std::abs(data_.qacc_[j * np + i]);
    }
    r -= cfg_.ctrl_cost * a2 + cfg_.qvel_cost * mv / data_.nv + cfg_.qacc_cost * ma / data_.nv;
    const bool done = stage_[i] >= kStages;
    reward_[i] = r;
    terminated_[i] = done;
    success_[i] = cfg_.success_rule == ReacherConfig::SuccessRule::kEpisode ? done : hit;
    subgoal_[i] = hit;
    stages_[i] = static_cast<uint8_t>(stage_[i]);
    write_obs(i);
  }
}

void ReacherEnv::start_episodes(std::span<const uint8_t> mask) {
  const kernels::ArticulatedModel& m = engine_.model();
  const size_t np = data_.n_pad;
  for (int i = 0; i < n_env(); ++i) {
    if (!mask[i]) continue;
    kernels::RngStream& g = rng(i);
    for (int j = 0; j < m.nq(); ++j)
      data_.qpos_[j * np + i] = static_cast<float>(m.qpos0[j]) + g.uniform(-cfg_.qpos_noise, cfg_.qpos_noise);
    for (int j = 0; j < m.nv(); ++j) {
      data_.qvel_[j * np + i] = g.uniform(-cfg_.qvel_noise, cfg_.qvel_noise);
      data_.qacc_[j * np + i] = 0.0f;
    }
    stage_[i] = 0;
    stay_count_[i] = 0;
  }
}

void ReacherEnv::observe_start(std::span<const uint8_t> mask) {
  for (int i = 0; i < n_env(); ++i) {
    if (!mask[i]) continue;
    stay_target_[i] = hand(i);
    write_obs(i);
  }
}

// ---- the scripted expert ----------------------------------------------------------------

namespace {
class ReacherExpert final : public BatchPolicy {
 public:
  explicit ReacherExpert(const ReacherEnv& env) : model_(env.engine().model()), data_(model_) {}

  void act(const BatchEnv& base, float* actions) override {
    const auto& env = dynamic_cast<const ReacherEnv&>(base);
    const int nv = model_.nv(), nu = model_.nu;
    std::vector<double> q(nv), v(nv), zero(nv, 0.0), g(nv);
    Eigen::Matrix<double, 6, Eigen::Dynamic> J;
    Eigen::MatrixXd M;
    for (int i = 0; i < env.n_env(); ++i) {
      env.qpos(i, q.data());
      env.qvel(i, v.data());
      const auto tgt = env.target(i);
      kernels::site_jacobian(model_, data_, q, env.hand_site(), J);
      const kernels::spatial::Vec3 hand = kernels::site_position(model_, data_, env.hand_site());
      kernels::spatial::Vec3 err = kernels::spatial::Vec3(tgt[0], tgt[1], tgt[2]) - hand;
      if (err.norm() > kMaxStep) err *= kMaxStep / err.norm();
      // Damped least squares: dq = J^T (J J^T + lambda^2 I)^-1 err.
      const Eigen::Matrix<double, 3, Eigen::Dynamic> Jp = J.bottomRows<3>();
      const Eigen::Matrix3d A = Jp * Jp.transpose() + kLambda * kLambda * Eigen::Matrix3d::Identity();
      const Eigen::VectorXd dq = Jp.transpose() * A.ldlt().solve(err);
      // PD toward q + dq, scaled by M, plus gravity compensation g(q) = rnea(q, 0, 0).
      kernels::rnea(model_, data_, q, zero, zero, g);
      kernels::crba(model_, data_, q, M);
      const Eigen::Map<const Eigen::VectorXd> vq(v.data(), nv);
      const Eigen::VectorXd tau = Eigen::Map<const Eigen::VectorXd>(g.data(), nv) + M * (kKp * dq - kKd * vq);
      for (int k = 0; k < nu; ++k)
        actions[size_t(i) * nu + k] = static_cast<float>(std::clamp(tau[model_.actuator_link[k]] / model_.gear[k], -1.0, 1.0));
    }
  }

 private:
  static constexpr double kLambda = 0.05;  // m: damping of the least-squares solve near singularities
  static constexpr double kMaxStep = 0.3;  // m: the Cartesian error is clipped to this before IK
  static constexpr double kKp = 200.0;     // 1/s^2 (about 14 rad/s bandwidth; stable at 0.04 s control period)
  static constexpr double kKd = 28.0;      // 1/s (critically damped)
  const kernels::ArticulatedModel& model_;
  kernels::RefData data_;
};
}  // namespace

std::unique_ptr<BatchPolicy> make_reacher_expert(const BatchEnv& env) {
  const auto* r = dynamic_cast<const ReacherEnv*>(&env);
  if (!r) throw std::invalid_argument("reacher expert: the env is not a reacher env");
  return std::make_unique<ReacherExpert>(*r);
}

EnvFamily reacher_family() {
  EnvFamily f;
  f.name = "reacher";
  f.description = "Multistage Reacher: 6-DoF arm on qmp's articulated engine, 5 tasks (3 subgoal sequences, sparse, stay)";
  f.make = [](int n_env, uint64_t seed, const EnvOptions& options) -> std::unique_ptr<BatchEnv> {
    ReacherConfig cfg;
    for (const auto& [key, value] : options) {
      if (key == "reward") {
        if (value == "paper") cfg.rewards = paper_rewards();
        else if (value == "released") cfg.rewards = released_rewards();
        else throw std::invalid_argument("reacher: env.reward = '" + value + "', expected paper or released");
      } else if (key == "success") {
        if (value == "episode") cfg.success_rule = ReacherConfig::SuccessRule::kEpisode;
        else if (value == "subgoal") cfg.success_rule = ReacherConfig::SuccessRule::kSubgoal;
        else throw std::invalid_argument("reacher: env.success = '" + value + "', expected episode or subgoal");
      } else if (key == "obs_hand") {
        if (value != "0" && value != "1") throw std::invalid_argument("reacher: env.obs_hand = '" + value + "', expected 0 or 1");
        cfg.obs_hand = value == "1";
      } else if (key == "model") {
        cfg.model_path = value;
      } else if (key == "arm") {
        if (value == "standard") cfg.model_path = io::data_path("models/arm6.xml");
        else if (value == "compact") cfg.model_path = io::data_path("models/arm6-compact.xml");
        else throw std::invalid_argument("reacher: env.arm = '" + value + "', expected standard or compact");
      } else {
        throw std::invalid_argument("reacher: unknown env option '" + key + "' (expected reward, success, obs_hand, arm, model)");
      }
    }
    if (options.count("arm") && options.count("model"))
      throw std::invalid_argument("reacher: env.arm and env.model both name the arm's model; give one");
    return std::make_unique<ReacherEnv>(cfg, round_robin_tasks(n_env, kReacherTasks), seed);
  };
  f.make_expert = [](const BatchEnv& env) { return make_reacher_expert(env); };
  return f;
}

}  // namespace qmp::sim::reacher
