#include "sim/articulated/articulated_env.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <stdexcept>

#include "kernels/param_block.hpp"

namespace qmp::sim::articulated {

std::vector<ActuatorDrive> one_action_per_actuator(int nu) {
  std::vector<ActuatorDrive> drives(nu);
  for (int k = 0; k < nu; ++k) drives[k] = ActuatorDrive{k, k, 1.0f};
  return drives;
}

ArticulatedEnv::ArticulatedEnv(kernels::ArticulatedModel model,
                               const std::function<BatchSpec(const kernels::ArticulatedModel&)>& spec_of, int frame_skip,
                               std::vector<int> task_of_instance, uint64_t seed)
    : BatchEnv(spec_of(model), std::move(task_of_instance), seed),
      engine_(std::move(model)),
      data_(engine_, n_env()),
      frame_skip_(frame_skip) {
  if (frame_skip_ < 1) throw std::invalid_argument(spec_.name + ": frame_skip must be at least 1");
}

void ArticulatedEnv::set_drives(std::vector<ActuatorDrive> drives) {
  std::vector<uint8_t> driven(engine_.model().nu, 0);
  for (const ActuatorDrive& d : drives) {
    if (d.actuator < 0 || d.actuator >= engine_.model().nu || driven[d.actuator]++)
      throw std::invalid_argument(fmt::format("{}: actuator {} is out of range or driven twice", spec_.name, d.actuator));
    if (d.action < 0 || d.action >= spec_.act_dim)
      throw std::invalid_argument(fmt::format("{}: actuator {} reads action {}, expected 0..{}", spec_.name, d.actuator,
                                              d.action, spec_.act_dim - 1));
  }
  drives_ = std::move(drives);
}

void ArticulatedEnv::qpos(int i, double* out) const {
  for (int j = 0; j < data_.nq; ++j) out[j] = data_.qpos_[size_t(j) * data_.n_pad + i];
}
void ArticulatedEnv::qvel(int i, double* out) const {
  for (int j = 0; j < data_.nv; ++j) out[j] = data_.qvel_[size_t(j) * data_.n_pad + i];
}

uint64_t ArticulatedEnv::state_hash() const {
  uint64_t h = 0xcbf29ce484222325ull;
  // Each block is (rows x n_pad); only the first n columns are instances.
  auto mix_rows = [&](const AlignedFloats& block, int rows) {
    for (int r = 0; r < rows; ++r) h = kernels::hash_bytes(block.data() + size_t(r) * data_.n_pad, sizeof(float) * data_.n, h);
  };
  mix_rows(data_.qpos_, data_.nq);
  mix_rows(data_.qvel_, data_.nv);
  // The soft limits' rows only when they can be nonzero, so that on the inelastic stop the hash is
  // the one builds before soft limits gave (their runs' summary.json state_hash).
  mix_rows(data_.lambda_, 3 * (engine_.contact.soft_limits ? data_.nsolver_pairs : data_.npair));
  mix_rows(data_.top_offset_, 3 * data_.ntop);
  return h;
}

void ArticulatedEnv::physics_step(const float* actions) {
  const int act_dim = spec_.act_dim;
  const size_t np = data_.n_pad;
  // One parallel pass: each unit of instances gets its controls, its frame_skip physics steps
  // with them held (with contacts, one collision pass), its sites, then the family's scoring,
  // while its state is in that core's cache. All of it is per instance (the hooks' contract).
  InstanceHooks hooks;
  hooks.before = [&](int first, int end) {
    // actions (act_dim x n, column-major) -> ctrl (nu x n_pad), then the family's.
    for (int i = first; i < end; ++i) {
      const float* a = actions + size_t(i) * act_dim;
      for (const ActuatorDrive& d : drives_)
        data_.ctrl_[size_t(d.actuator) * np + i] = d.scale * std::clamp(a[d.action], -1.0f, 1.0f);
    }
    drive_targets(actions, first, end);
  };
  hooks.after = [&](int first, int end) {
    score_step(actions, first, end);
    // A blown-up instance is flagged, counted and (by BatchEnv::step) reset.
    for (int i = first; i < end; ++i)
      if (data_.blown[i]) blown_[i] = 1;
    settle_instances(first, end);
  };
  engine_.step(data_, /*enforce_limits=*/true, threads_, frame_skip_, /*update_sites=*/true, &hooks);
}

void ArticulatedEnv::reset_instances(std::span<const uint8_t> mask) {
  bool any = false;
  for (int i = 0; i < n_env(); ++i) {
    if (!mask[i]) continue;
    data_.blown[i] = 0;
    any = true;
  }
  if (!any) return;
  start_episodes(mask);
  engine_.site_positions(data_, threads_);
  observe_start(mask);
}

}  // namespace qmp::sim::articulated
