#include "sim/manipulation/manipulation_env.hpp"

#include <omp.h>

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>

#include "sim/io/data_path.hpp"
#include "sim/mjcf/mjcf.hpp"

namespace qmp::sim::manipulation {

namespace {

const char* const kTaskNames[kTasks] = {"door-open", "door-close", "drawer-open", "drawer-close"};

std::string model_path_of(const ManipulationConfig& cfg) {
  return cfg.model_path.empty() ? io::data_path("models/door_drawer.xml") : cfg.model_path;
}

using Lookup = int (kernels::ArticulatedModel::*)(const std::string&) const;

// A named part the scene must have, by the model's lookup; the error names the file, the kind
// and the name, and lists what a scene needs (for `--set env.model=PATH` users).
int scene_part(const kernels::ArticulatedModel& m, Lookup lookup, const char* kind, const char* name, const std::string& path) {
  try {
    return (m.*lookup)(name);
  } catch (const std::out_of_range&) {
    throw std::invalid_argument(fmt::format("manipulation: {} has no {} '{}' (a manipulation scene needs the joints "
                                            "hand_x hand_y hand_z finger_r finger_l door_hinge drawer_slide, the position "
                                            "actuators hand_x hand_y hand_z finger_r finger_l, the sites hand tcp_base "
                                            "pad_r_site pad_l_site, and the top-level bodies door and drawer)",
                                            path, kind, name));
  }
}

}  // namespace

void advance_target(const ManipulationConfig& cfg, std::array<float, 3>& target, const float* action) {
  for (int k = 0; k < 3; ++k)
    target[k] = std::clamp(target[k] + std::clamp(action[k], -1.0f, 1.0f) * cfg.action_scale, cfg.target_lo[k],
                           cfg.target_hi[k]);
}

float gravity_sag(const kernels::ArticulatedModel& m, const std::string& path) {
  const int z = scene_part(m, &kernels::ArticulatedModel::joint_id, "joint", "hand_z", path);
  const int act = scene_part(m, &kernels::ArticulatedModel::actuator_id, "actuator", "hand_z", path);
  double carried = 0;
  for (int l = z; l < m.nlink; ++l) {
    int a = l;
    while (a >= 0 && a != z) a = m.parent[a];
    if (a == z) carried += m.inertia[l].m;
  }
  const double kp = -m.actuator_bias_q[act];
  if (!(kp > 0) || m.actuator_link[act] != z)
    throw std::invalid_argument(fmt::format("manipulation: {}: actuator hand_z must be a position actuator (kp > 0) on joint hand_z", path));
  return static_cast<float>(carried * -m.gravity[2] / kp);
}

ManipulationEnv::ManipulationEnv(ManipulationConfig config, std::vector<int> task_of_instance, uint64_t seed)
    : ArticulatedEnv(mjcf::load_mjcf_file(model_path_of(config)),
                     [&](const kernels::ArticulatedModel&) {
                       return BatchSpec{"manipulation", kObsDim, kActDim, kTasks, config.max_episode_steps};
                     },
                     config.frame_skip, std::move(task_of_instance), seed),
      cfg_(std::move(config)),
      tasks_(load_task_data(cfg_.tasks_path.empty() ? io::data_path("manipulation/tasks.toml") : cfg_.tasks_path)) {
  const kernels::ArticulatedModel& m = engine_.model();
  const std::string path = model_path_of(cfg_);
  using Model = kernels::ArticulatedModel;
  auto joint = [&](const char* name) { return scene_part(m, &Model::joint_id, "joint", name, path); };
  auto actuator = [&](const char* name) { return scene_part(m, &Model::actuator_id, "actuator", name, path); };
  auto site = [&](const char* name) { return scene_part(m, &Model::site_id, "site", name, path); };
  auto top = [&](const char* name) { return scene_part(m, &Model::top_id, "top-level body", name, path); };
  id_ = {joint("hand_x"), joint("hand_y"), joint("hand_z"), joint("finger_r"), joint("finger_l"), joint("door_hinge"),
         joint("drawer_slide"), actuator("hand_x"), actuator("hand_y"), actuator("hand_z"), actuator("finger_r"),
         actuator("finger_l"), site("hand"), site("tcp_base"), site("pad_r_site"), site("pad_l_site"),
         top("door"), top("drawer")};
  sag_ = gravity_sag(m, path);
  engine_.contact.soft_limits = cfg_.soft_limits;
  // Fingers: ctrl = [a3, -a3] (a3 = +1 closes); the hand's servos are drive_targets()'.
  set_drives({{id_.act_finger_r, 3, 1.0f}, {id_.act_finger_l, 3, -1.0f}});

  for (int t = 0; t < kTasks; ++t) configs_[t] = task_configs(tasks_, static_cast<Task>(t));
  const int n = n_env();
  target_.assign(n, {0, 0, 0});
  next_config_.assign(n, 0);
  config_.assign(n, 0);
  init_.resize(n);
  door_memo_.resize(n);
  std::array<int, kTasks> rank{};
  for (int i = 0; i < n; ++i) {
    const int t = task_[i];
    next_config_[i] = rank[t]++ % static_cast<int>(configs_[t].size());
  }
  describe(std::vector<std::string>(kTaskNames, kTaskNames + kTasks));
}

const TaskConfig& ManipulationEnv::episode_config(int i) const { return configs_[task_[i]][config_[i]]; }

SceneState ManipulationEnv::scene_state(int i) const { return scene_state(i, nullptr); }

SceneState ManipulationEnv::scene_state(int i, DoorMemo* memo) const {
  SceneState s{};
  auto site = [&](int id, float* out) {
    const auto p = site_position(id, i);
    std::copy(p.begin(), p.end(), out);
  };
  const size_t np = data_.n_pad;
  site(id_.site_hand, s.hand);
  site(id_.site_tcp_base, s.tcp);
  const float q_r = data_.qpos_[size_t(id_.finger_r) * np + i], q_l = data_.qpos_[size_t(id_.finger_l) * np + i];
  s.tcp[1] += 0.5f * (q_r + q_l);  // the fingers slide along world y; the tool centre is between them
  site(id_.site_pad_r, s.pad_r);
  site(id_.site_pad_l, s.pad_l);
  s.door_angle = data_.qpos_[size_t(id_.door_hinge) * np + i];
  s.drawer_q = data_.qpos_[size_t(id_.drawer_slide) * np + i];
  // Meta-World's handle points, from the placement and the joints (tasks.hpp), so that both
  // engines report the same point for the same state.
  const TaskConfig& c = episode_config(i);
  const uint32_t angle_bits = std::bit_cast<uint32_t>(s.door_angle);
  if (memo && memo->valid && memo->angle_bits == angle_bits) {
    std::copy_n(memo->handle, 3, s.door_handle);
    std::copy_n(memo->quat, 4, s.door_quat);
  } else {
    door_handle_point(tasks_, c.door_pos, s.door_angle, s.door_handle);
    door_link_quat(s.door_angle, s.door_quat);
    if (memo) {
      memo->valid = true;
      memo->angle_bits = angle_bits;
      std::copy_n(s.door_handle, 3, memo->handle);
      std::copy_n(s.door_quat, 4, memo->quat);
      door_observed_quat(tasks_, s.door_quat, memo->observed_quat);
    }
  }
  drawer_handle_point(tasks_, c.drawer_pos, s.drawer_q, s.drawer_handle);
  s.drawer_quat[0] = 1.0f;
  s.drawer_quat[1] = s.drawer_quat[2] = s.drawer_quat[3] = 0.0f;
  return s;
}

void ManipulationEnv::drive_targets(const float* actions, int first, int end) {
  const size_t np = data_.n_pad;
  for (int i = first; i < end; ++i) {
    advance_target(cfg_, target_[i], actions + size_t(i) * kActDim);
    data_.ctrl_[size_t(id_.act_x) * np + i] = target_[i][0];
    data_.ctrl_[size_t(id_.act_y) * np + i] = target_[i][1];
    data_.ctrl_[size_t(id_.act_z) * np + i] = target_[i][2] + sag_;
  }
}

void ManipulationEnv::score_step(const float* actions, int first, int end) {
  for (int i = first; i < end; ++i) {
    const SceneState s = observe(i);
    const Task t = static_cast<Task>(task_[i]);
    const TaskConfig& c = episode_config(i);
    float a[kActDim];
    for (int k = 0; k < kActDim; ++k) a[k] = std::clamp(actions[size_t(i) * kActDim + k], -1.0f, 1.0f);
    const StepResult r = manipulation::reward(tasks_, t, c, init_[i], s, a);
    reward_[i] = r.reward;
    success_[i] = r.success;
    terminated_[i] = 0;
  }
}

void ManipulationEnv::start_episodes(std::span<const uint8_t> mask) {
  const kernels::ArticulatedModel& m = engine_.model();
  const size_t np = data_.n_pad;
  const auto& door0 = m.top_pos[id_.top_door];
  const auto& drawer0 = m.top_pos[id_.top_drawer];
  // Written field by field (BatchData::set_state and set_top_offset would clear each instance's
  // 3 nsolver_pairs impulse rows, one cache line per row per instance); the impulses are cleared below,
  // row by row. Each instance's writes are its own, so the loop may run in parallel.
  const int threads = step_threads();
  const bool parallel = threads > 1 && n_env() >= articulated::kMinParallelBlocks * kernels::kLanes;
#pragma omp parallel num_threads(threads) if (parallel)
  {
#pragma omp for schedule(static)
    for (int i = 0; i < n_env(); ++i) {
      if (!mask[i]) continue;
      const int t = task_[i];
      config_[i] = next_config_[i];
      next_config_[i] = (next_config_[i] + 1) % static_cast<int>(configs_[t].size());
      const TaskConfig& c = configs_[t][config_[i]];
      for (int j = 0; j < m.nq(); ++j) data_.qpos(j, i) = static_cast<float>(m.qpos0[j]);
      data_.qpos(id_.hand_x, i) = static_cast<float>(c.hand0[0]);
      data_.qpos(id_.hand_y, i) = static_cast<float>(c.hand0[1]);
      data_.qpos(id_.hand_z, i) = static_cast<float>(c.hand0[2]);
      data_.qpos(id_.finger_r, i) = 0.0f;
      data_.qpos(id_.finger_l, i) = 0.0f;
      data_.qpos(id_.door_hinge, i) = static_cast<float>(c.door_angle0);
      data_.qpos(id_.drawer_slide, i) = static_cast<float>(c.drawer_q0);
      for (int j = 0; j < m.nv(); ++j) data_.qvel(j, i) = 0.0f;
      data_.blown[i] = 0;
      const float off[2][3] = {{c.door_pos[0] - float(door0[0]), c.door_pos[1] - float(door0[1]), c.door_pos[2] - float(door0[2])},
                               {c.drawer_pos[0] - float(drawer0[0]), c.drawer_pos[1] - float(drawer0[1]),
                                c.drawer_pos[2] - float(drawer0[2])}};
      const int tops[2] = {id_.top_door, id_.top_drawer};
      for (int o = 0; o < 2; ++o)
        for (int k = 0; k < 3; ++k) data_.top_offset_[size_t(3 * tops[o] + k) * np + i] = off[o][k];
      target_[i] = {c.hand0[0], c.hand0[1], c.hand0[2]};
      for (int k = 0; k < m.nu; ++k) data_.ctrl_[size_t(k) * np + i] = 0.0f;
    }
    // A new episode starts without contact history.
#pragma omp for schedule(static)
    for (int r = 0; r < 3 * data_.nsolver_pairs; ++r) {
      float* row = data_.lambda_.data() + size_t(r) * np;
      for (int i = 0; i < n_env(); ++i)
        if (mask[i]) row[i] = 0.0f;
    }
  }
}

void ManipulationEnv::observe_start(std::span<const uint8_t> mask) {
  const int threads = step_threads();
  const bool parallel = threads > 1 && n_env() >= articulated::kMinParallelBlocks * kernels::kLanes;
#pragma omp parallel for schedule(static) num_threads(threads) if (parallel)
  for (int i = 0; i < n_env(); ++i) {
    if (!mask[i]) continue;
    door_memo_[i].valid = false;  // a new placement of the door
    const SceneState s = observe(i);
    init_[i] = episode_init(tasks_, static_cast<Task>(task_[i]), episode_config(i), s);
  }
}

SceneState ManipulationEnv::observe(int i) {
  DoorMemo& memo = door_memo_[i];
  const SceneState s = scene_state(i, &memo);
  observation(tasks_, static_cast<Task>(task_[i]), episode_config(i), s, memo.observed_quat, obs_col(i));
  return s;
}

EnvFamily manipulation_family() {
  EnvFamily f;
  f.name = "manipulation";
  f.description = "Manipulation: door open/close and drawer open/close in one scene (Meta-World v2 rewards), "
                  "qmp's articulated engine with contacts, 4 tasks";
  f.make = [](int n_env, uint64_t seed, const EnvOptions& options) -> std::unique_ptr<BatchEnv> {
    ManipulationConfig cfg;
    for (const auto& [key, value] : options) {
      if (key == "model") {
        cfg.model_path = value;
      } else if (key == "tasks") {
        cfg.tasks_path = value;
      } else if (key == "joint_limits") {
        if (value != "soft" && value != "stop")
          throw std::invalid_argument("manipulation: env option joint_limits: expected soft or stop, got '" + value + "'");
        cfg.soft_limits = value == "soft";
      } else {
        throw std::invalid_argument("manipulation: unknown env option '" + key + "' (expected model, tasks, joint_limits)");
      }
    }
    return std::make_unique<ManipulationEnv>(cfg, round_robin_tasks(n_env, kTasks), seed);
  };
  f.make_expert = [](const BatchEnv& env) { return make_manipulation_expert(env); };
  return f;
}

namespace {
class ManipulationExpert final : public BatchPolicy {
 public:
  void act(const BatchEnv& env, float* actions) override {
    for (int i = 0; i < env.n_env(); ++i)
      expert_action(static_cast<Task>(env.task_ids()[i]), env.obs() + size_t(i) * kObsDim, actions + size_t(i) * kActDim);
  }
};
}  // namespace

std::unique_ptr<BatchPolicy> make_manipulation_expert(const BatchEnv& env) {
  if (!dynamic_cast<const ManipulationEnv*>(&env))
    throw std::invalid_argument("the manipulation expert needs a manipulation env, not '" + env.spec().name + "'");
  return std::make_unique<ManipulationExpert>();
}

}  // namespace qmp::sim::manipulation
