#pragma GCC optimize("fp-contract=fast")

#include "sim/articulated/engine.hpp"

#include "sim/articulated/model_check.hpp"
#include "sim/articulated/stages.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>

#include "kernels/articulated/reference.hpp"
#include "kernels/profile.hpp"

namespace qmp::sim::articulated {

using kernels::kLanes;
using kernels::Lanes;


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
  nsolver_pairs = engine.contact_model().nrow_pairs();
  lambda_ = AlignedFloats(size_t(std::max(nsolver_pairs, 1)) * 3 * n_pad);
  limit_row_ = AlignedFloats(size_t(std::max(nv, 1)) * n_pad);
  impulses_live.assign(size_t(npair) * (n_pad / kernels::kLanes), 1);
  distances_live.assign(size_t(npair) * (n_pad / kernels::kLanes), 0);  // contact_dist_ starts at +inf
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
  for (int r = 0; r < 3 * nsolver_pairs; ++r) lambda_[size_t(r) * n_pad + i] = 0.0f;
  blown[i] = 0;
}

void BatchData::set_top_offset(int i, int top, float dx, float dy, float dz) {
  if (i < 0 || i >= n) throw std::out_of_range("BatchData::set_top_offset: instance out of range");
  if (top < 0 || top >= ntop) throw std::out_of_range("BatchData::set_top_offset: top-level body out of range");
  top_offset_[size_t(3 * top) * n_pad + i] = dx;
  top_offset_[size_t(3 * top + 1) * n_pad + i] = dy;
  top_offset_[size_t(3 * top + 2) * n_pad + i] = dz;
  for (int r = 0; r < 3 * nsolver_pairs; ++r) lambda_[size_t(r) * n_pad + i] = 0.0f;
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
  // Trees (a root link and its descendants) and whether their block of A is constant.
  const int nv = model_.nv();
  std::vector<int> root(nv);
  std::vector<std::vector<int>> trees;
  std::vector<int> tree_of(nv);
  for (int i = 0; i < nv; ++i) {
    root[i] = model_.parent[i] < 0 ? i : root[model_.parent[i]];
    if (root[i] == i) trees.emplace_back();
    tree_of[i] = root[i] == i ? int(trees.size()) - 1 : tree_of[root[i]];
    trees[tree_of[i]].push_back(i);
  }
  std::vector<char> constant(trees.size());
  for (size_t t = 0; t < trees.size(); ++t) {
    bool slides = true;
    for (int i : trees[t]) slides = slides && model_.joint_type[i] == kernels::JointType::kSlide;
    constant[t] = trees[t].size() == 1 || slides;
    if (!constant[t]) {
      varying_trees_.push_back(trees[t]);
      varying_solves_ = std::max(varying_solves_, int(trees[t].size()));
    }
  }
  // The constant blocks, from ABA solves at qpos0 (all lanes alike).
  inv_mass_const_.assign(size_t(nv) * nv, Lanes{});
  if (nv > 0) {
    std::vector<float> q(size_t(nv) * kLanes), zero(size_t(nv) * kLanes, 0.0f), e(size_t(nv) * kLanes, 0.0f),
        col(size_t(nv) * kLanes);
    for (int j = 0; j < nv; ++j) std::fill_n(q.data() + j * kLanes, kLanes, static_cast<float>(model_.qpos0[j]));
    for (int j = 0; j < nv; ++j) {
      if (!constant[tree_of[j]]) continue;
      std::fill_n(e.data() + j * kLanes, kLanes, 1.0f);
      kernels::aba_lanes(lanes_no_gravity_, q.data(), zero.data(), e.data(), col.data(), kLanes, h_damping_.data(), nullptr);
      std::fill_n(e.data() + j * kLanes, kLanes, 0.0f);
      for (int i : trees[tree_of[j]]) inv_mass_const_[size_t(i) * nv + j] = kernels::lanes_load(col.data() + i * kLanes);
    }
  }
  for (int i = 0; i < nv; ++i)
    for (int j = 0; j < nv; ++j)
      if (const float a = inv_mass_const_[size_t(i) * nv + j][0]; a != 0.0f) inv_mass_entries_.push_back({i, j, a});
  // Trees whose bias cannot depend on the state: slides only (no rotation, so no velocity-product
  // forces, and gravity along fixed axes), or one hinge on an axis parallel to gravity (a single
  // rotating body has no Coriolis term about its axis, and gravity no moment about it). When
  // every tree is such (and A is constant), the bias is computed once, at qpos0 and rest, and
  // the kinetic energy is 1/2 v^T M v with the constant M.
  bool constant_bias = varying_solves_ == 0 && nv > 0;
  for (size_t t = 0; t < trees.size() && constant_bias; ++t) {
    bool slides = true;
    for (int i : trees[t]) slides = slides && model_.joint_type[i] == kernels::JointType::kSlide;
    if (slides) continue;
    const int i = trees[t][0];
    const kernels::spatial::Vec3 axis = model_.X_tree[i].E.row(2).transpose();  // the root joint's axis in world
    constant_bias = trees[t].size() == 1 && axis.cross(model_.gravity).norm() <= 1e-12 * model_.gravity.norm();
  }
  if (constant_bias) {
    std::vector<float> q(size_t(nv) * kLanes), zero(size_t(nv) * kLanes, 0.0f), b(size_t(nv) * kLanes);
    for (int j = 0; j < nv; ++j) std::fill_n(q.data() + j * kLanes, kLanes, static_cast<float>(model_.qpos0[j]));
    kernels::bias_lanes(lanes_, q.data(), zero.data(), b.data(), kLanes, nullptr);
    for (int j = 0; j < nv; ++j) bias_const_.push_back(b[size_t(j) * kLanes]);
    kernels::RefData rd(model_);
    Eigen::MatrixXd M;
    kernels::crba(model_, rd, model_.qpos0, M);
    for (int i = 0; i < nv; ++i)
      for (int j = 0; j < nv; ++j) {
        const double m = M(i, j) - (i == j ? model_.armature[i] : 0.0);  // the ABA's energy leaves armature out
        if (m != 0.0) mass_entries_.push_back({i, j, static_cast<float>(m)});
      }
  }
}

const Lanes* Engine::block_inverse_mass(const BatchData& d, int b, Lanes* A_inv) const {
  if (varying_solves_ == 0) return inv_mass_const_.data();
  const int nv = model_.nv();
  const size_t off = size_t(b) * kLanes;
  std::copy(inv_mass_const_.begin(), inv_mass_const_.end(), A_inv);
  float q[kernels::kMaxLanesLinks * kLanes], zero[kernels::kMaxLanesLinks * kLanes] = {},
      e[kernels::kMaxLanesLinks * kLanes] = {}, col[kernels::kMaxLanesLinks * kLanes];
  for (int j = 0; j < nv; ++j) std::copy_n(d.qpos_.data() + size_t(j) * d.n_pad + off, kLanes, q + j * kLanes);
  // Solve c gives column c of every varying tree at once: the trees' responses do not mix.
  for (int c = 0; c < varying_solves_; ++c) {
    for (const auto& t : varying_trees_)
      if (c < int(t.size())) std::fill_n(e + t[c] * kLanes, kLanes, 1.0f);
    kernels::aba_lanes(lanes_no_gravity_, q, zero, e, col, kLanes, h_damping_.data(), nullptr);
    for (const auto& t : varying_trees_) {
      if (c >= int(t.size())) continue;
      std::fill_n(e + t[c] * kLanes, kLanes, 0.0f);
      for (int i : t) A_inv[i * nv + t[c]] = kernels::lanes_load(col + i * kLanes);
    }
  }
  return A_inv;
}

namespace {

// One substep of one block without contacts.
void substep(const Engine& e, BatchData& d, int b, bool enforce_limits) {
  stage_forces(e, d, b);
  stage_dynamics(e, d, b);
  stage_velocities(e, d, b);
  stage_checks(e, d, b, stage_positions(e, d, b, enforce_limits));
}

// One control step with contacts of the unit of blocks b .. b + nb - 1: collision per block,
// the contacts regrouped into solver blocks, then the substeps: each block's own stages, and the
// constraint passes on the solver blocks.
void control_step_with_contacts(const Engine& e, BatchData& d, int b, int nb, bool enforce_limits, int n_steps,
                                bool update_sites) {
  thread_local UnitContacts unit;
  thread_local ContactScratch solver[kContactUnitBlocks];
  stage_collision(e, d, b, nb, unit, static_cast<float>(n_steps * e.model().timestep), enforce_limits);
  const int n_solver = stage_pack_contacts(e, d, b, nb, unit, solver);
  kernels::LanesI finite[kContactUnitBlocks];
  for (int k = 0; k < n_steps; ++k) {
    for (int i = 0; i < nb; ++i) {
      stage_forces(e, d, b + i);
      stage_dynamics(e, d, b + i);
      stage_velocities(e, d, b + i);
    }
    stage_constraints(e, d, solver, n_solver, true);
    for (int i = 0; i < nb; ++i) finite[i] = stage_positions(e, d, b + i, enforce_limits);
    stage_constraints(e, d, solver, n_solver, false);
    for (int i = 0; i < nb; ++i) stage_checks(e, d, b + i, finite[i]);
  }
  for (int v = 0; v < n_solver; ++v) scatter_impulses(solver[v], d.lambda_.data(), d.n_pad);
  if (update_sites)
    for (int i = 0; i < nb; ++i) e.block_site_positions(d, b + i);
}

}  // namespace

void Engine::step(BatchData& d, bool enforce_limits, int threads, int n_steps, bool update_sites,
                  const InstanceHooks* hooks) const {
  const int nblock = d.n_pad / kLanes;
  const int nt = threads > 0 ? threads : omp_get_max_threads();
  // Blocks b .. b + nb - 1 hold instances [16 b, 16 (b + nb)), the padding lanes left out.
  auto before = [&](int b, int nb) {
    if (hooks && hooks->before) hooks->before(b * kLanes, std::min((b + nb) * kLanes, d.n));
  };
  auto after = [&](int b, int nb) {
    if (hooks && hooks->after) hooks->after(b * kLanes, std::min((b + nb) * kLanes, d.n));
  };
  // Blocks are independent, so results do not depend on the schedule.
  const kernels::profile::Region region("arm.step");
  if (model_.npair > 0 && contact.enabled) {
    // Units of kContactUnitBlocks blocks (control_step_with_contacts): fixed, so the regrouping
    // of their contacts does not depend on the thread count. Each thread owns the contiguous
    // units a static schedule would give it, the columns the envs' per-instance loops (static)
    // give it too, so a step's state stays in that core's cache (1.18x against dynamic chunks at
    // N = 4096 on 2 threads); it takes its own from the front, then helps the others from the
    // back of theirs, so one slow or descheduled thread does not hold its half up.
    const int nunit = (nblock + kContactUnitBlocks - 1) / kContactUnitBlocks;
    auto run_unit = [&](int u) {
      const int b = u * kContactUnitBlocks, nb = std::min(kContactUnitBlocks, nblock - b);
      before(b, nb);
      control_step_with_contacts(*this, d, b, nb, enforce_limits, n_steps, update_sites);
      after(b, nb);
    };
    constexpr int kMaxOwners = 64;
    std::atomic<uint64_t> left[kMaxOwners];  // per owner: (next << 32) | end of its unclaimed units
    const int owners = std::min(nblock >= kMinParallelBlocks ? nt : 1, kMaxOwners);
    for (int t = 0; t < owners; ++t)
      left[t].store(uint64_t(t * nunit / owners) << 32 | uint64_t((t + 1) * nunit / owners), std::memory_order_relaxed);
    // Claims the front (own) or the back (another's) unclaimed unit of owner t; -1 when none.
    auto claim = [&](int t, bool front) {
      uint64_t v = left[t].load(std::memory_order_relaxed);
      for (;;) {
        const uint32_t next = uint32_t(v >> 32), end = uint32_t(v);
        if (next >= end) return -1;
        const uint64_t want = front ? (uint64_t(next + 1) << 32 | end) : (uint64_t(next) << 32 | (end - 1));
        if (left[t].compare_exchange_weak(v, want, std::memory_order_relaxed)) return int(front ? next : end - 1);
      }
    };
#pragma omp parallel num_threads(owners) if (owners > 1)
    {
      const kernels::profile::ThreadWork work;
      // (A team smaller than asked leaves some owners' units to the others' second loop.)
      const int me = omp_get_thread_num();
      for (int u; (u = claim(me, true)) >= 0;) run_unit(u);
      for (int k = 1; k < owners; ++k)
        for (int u; (u = claim((me + k) % owners, false)) >= 0;) run_unit(u);
    }
    return;
  }
  // Dynamic chunks: on a shared machine one thread is often descheduled, and the other should
  // not wait for its fixed half.
#pragma omp parallel for schedule(dynamic, 4) num_threads(nt) if (nblock >= kMinParallelBlocks && nt > 1)
  for (int b = 0; b < nblock; ++b) {
    const kernels::profile::ThreadWork work;
    before(b, 1);
    for (int k = 0; k < n_steps; ++k) substep(*this, d, b, enforce_limits);
    if (update_sites) block_site_positions(d, b);
    after(b, 1);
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
  for (int b = 0; b < nblock; ++b) block_site_positions(d, b);
}

void Engine::block_site_positions(BatchData& d, int b) const {
  if (model_.nsite == 0) return;
  const size_t off = size_t(b) * kLanes;
  kernels::site_positions_lanes(lanes_, model_, d.qpos_.data() + off, d.n_pad, d.site_xpos_.data() + off,
                                d.ntop > 0 ? d.top_offset_.data() + off : nullptr);
}

}  // namespace qmp::sim::articulated
