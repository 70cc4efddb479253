// Manipulation (4 tasks: door open, door close, drawer open, drawer close) on qmp's articulated
// engine with contacts, in one scene (sim/data/models/door_drawer.xml). The facts are in the spec
// (ENVIRONMENTS.md, section 3); the task logic (Meta-World v2 rewards, success, the 50 fixed
// configurations, the observation, the scripted experts) is sim/manipulation/tasks.hpp, shared
// with the MuJoCo harness; this file is the batched env around the engine.
//
// Per env step (frame skip 5 physics steps of 2.5 ms, the action held):
//   target += clip(a[0:3], -1, 1) * action_scale, clipped to the target box (Meta-World's mocap);
//   the hand's three position actuators track the target (plus the static sag under gravity);
//   fingers: ctrl = [a3, -a3] (a3 = +1 closes).
// Episodes last 500 steps and never terminate (Meta-World's rule); success is per step, and an
// evaluation counts an episode as a success if any step succeeded (rl/eval.hpp).
// Reset: each instance cycles through its task's 50 configurations, one per reset, starting at
// its rank among the instances of its task; the door and drawer (top-level bodies) are placed
// per instance.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "sim/articulated/articulated_env.hpp"
#include "sim/manipulation/tasks.hpp"
#include "sim/registry.hpp"

namespace qmp::sim::manipulation {

struct ManipulationConfig {
  std::string model_path;   // the scene's MJCF; empty: the data root's models/door_drawer.xml
  std::string tasks_path;   // the task constants; empty: the data root's manipulation/tasks.toml
  // The door's and the drawer's joint limits: MuJoCo's soft limit (true; since 2026-12-25) or the
  // inelastic stop the runs before it trained with (env option joint_limits = soft | stop).
  bool soft_limits = true;
  int frame_skip = 5;       // physics steps per env step (0.0125 s)
  int max_episode_steps = 500;
  float action_scale = 0.01f;                       // m of target motion per unit action
  std::array<float, 3> target_lo{-0.5f, 0.4f, 0.05f};  // Meta-World's mocap box
  std::array<float, 3> target_hi{0.5f, 1.0f, 0.5f};
};

// Meta-World's mocap step: target += clip(a[0:3], -1, 1) * action_scale, clipped to the box.
void advance_target(const ManipulationConfig& cfg, std::array<float, 3>& target, const float* action);
// The hand's static drop under gravity on its z position actuator, m g / kp (m: everything the
// hand_z joint carries), which the env adds to the z target: Meta-World's mocap weld does not sag.
// Throws naming the file when hand_z is not a joint driven by a position actuator of that name.
float gravity_sag(const kernels::ArticulatedModel& m, const std::string& path);

class ManipulationEnv final : public articulated::ArticulatedEnv {
 public:
  ManipulationEnv(ManipulationConfig config, std::vector<int> task_of_instance, uint64_t seed);

  const ManipulationConfig& config() const { return cfg_; }
  const TaskData& task_data() const { return tasks_; }
  // The physics state of instance i as the task logic reads it (after the last step or reset).
  SceneState scene_state(int i) const;
  // The configuration instance i's current episode runs.
  const TaskConfig& episode_config(int i) const;
  std::array<float, 3> target(int i) const { return target_[i]; }

 protected:
  // The hand's servos track the mocap target the actions move; the fingers are plain drives.
  void drive_targets(const float* actions, int first, int end) override;
  void score_step(const float* actions, int first, int end) override;
  void start_episodes(std::span<const uint8_t> mask) override;
  void observe_start(std::span<const uint8_t> mask) override;

 private:
  ManipulationConfig cfg_;
  TaskData tasks_;
  std::array<std::vector<TaskConfig>, kTasks> configs_;  // 50 per task
  // Indices into the model, looked up once by name.
  struct Ids {
    int hand_x, hand_y, hand_z, finger_r, finger_l, door_hinge, drawer_slide;  // joints (= dofs)
    int act_x, act_y, act_z, act_finger_r, act_finger_l;                          // actuators
    int site_hand, site_tcp_base, site_pad_r, site_pad_l;
    int top_door, top_drawer;
  } id_{};
  float sag_ = 0;                             // m: the hand's static drop under gravity, fed forward on z
  std::vector<std::array<float, 3>> target_;  // (n_env) the mocap target
  std::vector<int> next_config_;              // (n_env) the configuration the next reset uses
  std::vector<int> config_;                   // (n_env) the configuration of the current episode
  std::vector<EpisodeInit> init_;             // (n_env)
  // Per instance, what the door's angle gives (its link quaternion, handle point and observed
  // quaternion: trigonometry and a matrix-to-quaternion conversion) at the angle they were last
  // computed for. The door rests in most instances most of the time; the same function of the
  // same angle (bit for bit) gives the same values. A reset (new placement) clears it.
  struct DoorMemo {
    bool valid = false;
    uint32_t angle_bits = 0;
    float quat[4], handle[3], observed_quat[4];
  };
  std::vector<DoorMemo> door_memo_;  // (n_env)
  // scene_state(i), the door's part from memo when it holds the angle (else computed into it);
  // memo null: computed.
  SceneState scene_state(int i, DoorMemo* memo) const;
  // The scene state and the observation of instance i, through its door memo.
  SceneState observe(int i);
};

// The family: "manipulation". Options: model=PATH, tasks=PATH, joint_limits=soft|stop.
EnvFamily manipulation_family();

// The four Meta-World v2 scripted policies (tasks.hpp, expert_action), on each instance's obs.
std::unique_ptr<BatchPolicy> make_manipulation_expert(const BatchEnv& env);

}  // namespace qmp::sim::manipulation
