// The part every env on the articulated engine shares (the Multistage Reacher, Manipulation):
// it owns the Engine and the instances' BatchData, maps actions to actuator controls, runs the
// frame skip, places the sites, and flags an instance whose physics blew up (BatchData::blown)
// so that BatchEnv::step() counts it and resets it alone. A family keeps only its task logic:
// observation, reward, success, the initial state of an episode.
//
// One env step, for every instance (the family's hooks in brackets), in one parallel pass over
// the engine's units of instances (InstanceHooks):
//   ctrl[actuator] = scale * clip(a[action], -1, 1) for each ActuatorDrive (set_drives),
//   [drive_targets]   the ctrl of the other actuators (e.g. a servo tracking an integrated target),
//   physics           frame_skip engine steps with the controls held, then the site positions,
//   [score_step]      obs, reward, terminated, success of the transition,
//   blown             BatchData::blown -> BatchEnv::blown_.
// The two step hooks get a range of instances [first, end), on any thread, disjoint from the
// other calls' ranges: they may read and write only those instances' own state.
// One reset of the masked instances:
//   [start_episodes]  the new initial state in data_ (its blown flag is cleared first),
//   sites             the site positions (when any instance was reset),
//   [observe_start]   the first obs of each new episode.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "kernels/articulated/model.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/batch.hpp"

namespace qmp::sim::articulated {

// One actuator whose ctrl is a function of this step's action alone: scale * clip(a[action], -1, 1).
// An actuator without one is the family's (drive_targets()), e.g. a servo on an integrated target.
struct ActuatorDrive {
  int actuator = 0;
  int action = 0;
  float scale = 1.0f;
};

// Actuator k driven by action k, unscaled (a torque arm whose actions are its motors' controls).
std::vector<ActuatorDrive> one_action_per_actuator(int nu);

class ArticulatedEnv : public BatchEnv {
 public:
  const Engine& engine() const { return engine_; }
  const BatchData& data() const { return data_; }
  int frame_skip() const { return frame_skip_; }
  std::span<const ActuatorDrive> drives() const { return drives_; }

  // World position of site `site` of instance i (after the last step or reset).
  std::array<float, 3> site_position(int site, int i) const {
    return {data_.site_pos(site, 0, i), data_.site_pos(site, 1, i), data_.site_pos(site, 2, i)};
  }
  void qpos(int i, double* out) const;  // (nq)
  void qvel(int i, double* out) const;  // (nv)
  // FNV-1a over the physics state of the n_env instances (qpos, qvel, contact impulses, placements):
  // equal hashes, equal states, for any thread count and SIMD width (padding lanes are left out).
  uint64_t state_hash() const;

 protected:
  // spec_of: the family's spec from the model (its obs and action sizes may depend on nq, nv, nu).
  ArticulatedEnv(kernels::ArticulatedModel model, const std::function<BatchSpec(const kernels::ArticulatedModel&)>& spec_of,
                 int frame_skip, std::vector<int> task_of_instance, uint64_t seed);

  // Called by the family's constructor once it knows its actuators (none: every ctrl is the
  // family's). Each actuator at most once, each action in [0, act_dim).
  void set_drives(std::vector<ActuatorDrive> drives);
  // The ctrl of the actuators without a drive, for instances [first, end); actions are the raw
  // (act_dim x n_env).
  virtual void drive_targets(const float* /*actions*/, int /*first*/, int /*end*/) {}
  // After the physics and the sites: obs_, reward_, terminated_, success_ of instances [first, end).
  virtual void score_step(const float* actions, int first, int end) = 0;
  // The masked instances' new initial state in data_ (qpos, qvel, ctrl, placements).
  virtual void start_episodes(std::span<const uint8_t> mask) = 0;
  // With the sites of the new state placed: the first obs of each masked instance.
  virtual void observe_start(std::span<const uint8_t> mask) = 0;

  Engine engine_;
  BatchData data_;

 private:
  void physics_step(const float* actions) final;
  void reset_instances(std::span<const uint8_t> mask) final;

  int frame_skip_;
  std::vector<ActuatorDrive> drives_;
};

}  // namespace qmp::sim::articulated
