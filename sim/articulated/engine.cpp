#pragma GCC optimize("fp-contract=fast")

#include "sim/articulated/engine.hpp"

#include "sim/articulated/model_check.hpp"
#include "sim/articulated/stages.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>

#include "kernels/profile.hpp"

namespace qmp::sim::articulated {

using kernels::kLanes;
using kernels::Lanes;

// Below this many lane blocks a fork/join costs more than it saves (measured on 2 cores: at
// N = 64 two threads were 10x slower than one), so small batches run on the calling thread.
constexpr int kMinParallelBlocks = 8;

void AlignedFree::operator()(float* p) const { std::free(p); }

AlignedFloats::AlignedFloats(size_t n) : n_(n) {
  const size_t bytes = ((n * sizeof(float) + 63) / 64) * 64;
  float* p = static_cast<float*>(std::aligned_alloc(64, std::max<size_t>(bytes, 64)));
  if (!p) throw std::bad_alloc();
  std::fill(p, p + n, 0.0f);
  p_.reset(p);
}

BatchData::BatchData(const Engine& engine, int n_env) {
  if (n_env < 1) throw std::invalid_argument("BatchData: n_env must be at least 1");
  const kernels::ArticulatedModel& m = engine.model();
  n = n_env;
  n_pad = (n_env + kLanes - 1) / kLanes * kLanes;
  nq = m.nq();
  nv = m.nv();
  nu = m.nu;
  nsite = m.nsite;
  qpos_ = AlignedFloats(size_t(nq) * n_pad);
  qvel_ = AlignedFloats(size_t(nv) * n_pad);
  ctrl_ = AlignedFloats(size_t(std::max(nu, 1)) * n_pad);
  qfrc_ = AlignedFloats(size_t(nv) * n_pad);
  qacc_ = AlignedFloats(size_t(nv) * n_pad);
  site_xpos_ = AlignedFloats(size_t(std::max(nsite, 1)) * 3 * n_pad);
  kinetic_ = AlignedFloats(n_pad);
  npair = m.npair;
  ntop = m.ntop;
  top_offset_ = AlignedFloats(size_t(std::max(ntop, 1)) * 3 * n_pad);
  lambda_ = AlignedFloats(size_t(std::max(npair, 1)) * 3 * n_pad);
  contact_dist_ = AlignedFloats(size_t(std::max(npair, 1)) * n_pad);
  std::fill(contact_dist_.data(), contact_dist_.data() + contact_dist_.size(), std::numeric_limits<float>::infinity());
  blown.assign(n_pad, 0);
  for (int j = 0; j < nq; ++j)
    for (int i = 0; i < n_pad; ++i) qpos(j, i) = static_cast<float>(m.qpos0[j]);
}

void BatchData::set_state(int i, std::span<const double> q, std::span<const double> v) {
  if (i < 0 || i >= n) throw std::out_of_range("BatchData::set_state: instance out of range");
  if (int(q.size()) != nq || int(v.size()) != nv) throw std::invalid_argument("BatchData::set_state: wrong sizes");
  for (int j = 0; j < nq; ++j) qpos(j, i) = static_cast<float>(q[j]);
  for (int j = 0; j < nv; ++j) qvel(j, i) = static_cast<float>(v[j]);
  // A new state starts without contact history: warm-starting it from the old one would be wrong.
  for (int r = 0; r < 3 * npair; ++r) lambda_[size_t(r) * n_pad + i] = 0.0f;
  blown[i] = 0;
}

void BatchData::set_top_offset(int i, int top, float dx, float dy, float dz) {
  if (i < 0 || i >= n) throw std::out_of_range("BatchData::set_top_offset: instance out of range");
  if (top < 0 || top >= ntop) throw std::out_of_range("BatchData::set_top_offset: top-level body out of range");
  top_offset_[size_t(3 * top) * n_pad + i] = dx;
  top_offset_[size_t(3 * top + 1) * n_pad + i] = dy;
  top_offset_[size_t(3 * top + 2) * n_pad + i] = dz;
  for (int r = 0; r < 3 * npair; ++r) lambda_[size_t(r) * n_pad + i] = 0.0f;
}

void BatchData::set_ctrl(int i, std::span<const double> u) {
  if (i < 0 || i >= n) throw std::out_of_range("BatchData::set_ctrl: instance out of range");
  if (int(u.size()) != nu) throw std::invalid_argument("BatchData::set_ctrl: wrong size");
  for (int k = 0; k < nu; ++k) ctrl(k, i) = static_cast<float>(u[k]);
}

namespace {
// Checked before the lanes model copies it into float.
kernels::ArticulatedModel checked(kernels::ArticulatedModel model) {
  check_model(model);
  return model;
}
}  // namespace

namespace {
kernels::LanesModel without_gravity(const kernels::ArticulatedModel& model) {
  kernels::LanesModel m(model);
  m.gravity[0] = m.gravity[1] = m.gravity[2] = 0.0f;
  return m;
}
}  // namespace

Engine::Engine(kernels::ArticulatedModel model)
    : model_(checked(std::move(model))), lanes_(model_), lanes_no_gravity_(without_gravity(model_)), contact_model_(model_) {
  for (int j = 0; j < model_.nv(); ++j) h_damping_.push_back(static_cast<float>(model_.timestep * model_.damping[j]));
}

namespace {

// One substep of one block without contacts.
void substep(const Engine& e, BatchData& d, int b, bool enforce_limits) {
  stage_forces(e, d, b);
  stage_dynamics(e, d, b);
  stage_velocities(e, d, b);
  stage_checks(e, d, b, stage_positions(e, d, b, enforce_limits));
}

// One control step of one block with contacts: collision once, then the substeps.
void control_step_with_contacts(const Engine& e, BatchData& d, int b, bool enforce_limits, int n_steps) {
  thread_local ContactScratch scratch;
  stage_collision(e, d, b, scratch);
  for (int k = 0; k < n_steps; ++k) {
    stage_forces(e, d, b);
    stage_dynamics(e, d, b);
    stage_velocities(e, d, b);
    stage_constraints(e, d, b, scratch, true);
    const kernels::LanesI finite = stage_positions(e, d, b, enforce_limits);
    stage_constraints(e, d, b, scratch, false);
    stage_checks(e, d, b, finite);
  }
}

}  // namespace

void Engine::step(BatchData& d, bool enforce_limits, int threads, int n_steps) const {
  const int nblock = d.n_pad / kLanes;
  const int nt = threads > 0 ? threads : omp_get_max_threads();
  // Dynamic chunks: on a shared machine one thread is often descheduled, and the other should
  // not wait for its fixed half. Blocks are independent, so results do not depend on the schedule.
  const kernels::profile::Region region("arm.step");
#pragma omp parallel for schedule(dynamic, 4) num_threads(nt) if (nblock >= kMinParallelBlocks && nt > 1)
  for (int b = 0; b < nblock; ++b) {
    const kernels::profile::ThreadWork work;
    if (model_.npair > 0 && contact.enabled)
      control_step_with_contacts(*this, d, b, enforce_limits, n_steps);
    else
      for (int k = 0; k < n_steps; ++k) substep(*this, d, b, enforce_limits);
  }
}

void Engine::forward(BatchData& d, bool implicit_damping, int threads) const {
  const int nblock = d.n_pad / kLanes;
  const int nt = threads > 0 ? threads : omp_get_max_threads();
#pragma omp parallel for schedule(static) num_threads(nt) if (nblock >= kMinParallelBlocks && nt > 1)
  for (int b = 0; b < nblock; ++b) {
    const size_t off = size_t(b) * kLanes;
    stage_forces(*this, d, b);
    kernels::aba_lanes(lanes_, d.qpos_.data() + off, d.qvel_.data() + off, d.qfrc_.data() + off, d.qacc_.data() + off,
                       d.n_pad, implicit_damping ? h_damping_.data() : nullptr, d.kinetic_.data() + off);
  }
}

void Engine::site_positions(BatchData& d, int threads) const {
  if (model_.nsite == 0) return;
  const int nblock = d.n_pad / kLanes;
  const int nt = threads > 0 ? threads : omp_get_max_threads();
#pragma omp parallel for schedule(static) num_threads(nt) if (nblock >= kMinParallelBlocks && nt > 1)
  for (int b = 0; b < nblock; ++b) {
    const size_t off = size_t(b) * kLanes;
    kernels::site_positions_lanes(lanes_, model_, d.qpos_.data() + off, d.n_pad, d.site_xpos_.data() + off,
                                  d.ntop > 0 ? d.top_offset_.data() + off : nullptr);
  }
}

}  // namespace qmp::sim::articulated
