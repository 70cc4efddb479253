#pragma GCC optimize("fp-contract=fast")

#include "sim/articulated/stages.hpp"

#include <algorithm>
#include <vector>

#include "kernels/profile.hpp"
#include "sim/articulated/engine.hpp"

namespace qmp::sim::articulated {

using kernels::kLanes;
using kernels::Lanes;

namespace {

size_t block_offset(int block) { return size_t(block) * kLanes; }

}  // namespace

void stage_forces(const Engine& e, BatchData& d, int block) {
  const kernels::ArticulatedModel& m = e.model();
  const size_t st = d.n_pad, off = block_offset(block);
  for (int j = 0; j < m.nv(); ++j)
    kernels::lanes_store(d.qfrc_.data() + j * st + off,
                         kernels::lanes_load(d.qvel_.data() + j * st + off) * static_cast<float>(-m.damping[j]));
  for (int k = 0; k < m.nu; ++k) {
    Lanes u = kernels::lanes_load(d.ctrl_.data() + k * st + off);
    if (m.ctrllimited[k]) {
      const Lanes lo = kernels::lanes_splat(static_cast<float>(m.ctrl_lo[k]));
      const Lanes hi = kernels::lanes_splat(static_cast<float>(m.ctrl_hi[k]));
      u = u < lo ? lo : u;
      u = u > hi ? hi : u;
    }
    const int j = m.actuator_link[k];
    const float gear = static_cast<float>(m.gear[k]);
    Lanes s = u * static_cast<float>(m.actuator_gain[k]);
    if (m.actuator_bias_q[k] != 0.0)
      s = s + kernels::lanes_load(d.qpos_.data() + j * st + off) * static_cast<float>(m.actuator_bias_q[k] * m.gear[k]);
    if (m.forcelimited[k]) {
      const Lanes lo = kernels::lanes_splat(static_cast<float>(m.force_lo[k]));
      const Lanes hi = kernels::lanes_splat(static_cast<float>(m.force_hi[k]));
      s = s < lo ? lo : s;
      s = s > hi ? hi : s;
    }
    float* f = d.qfrc_.data() + j * st + off;
    kernels::lanes_store(f, kernels::lanes_load(f) + s * gear);
  }
}

void stage_dynamics(const Engine& e, BatchData& d, int block) {
  const size_t off = block_offset(block);
  if (e.constant_inverse_mass()) {
    // A is constant: qacc = A^-1 (tau - bias), with the bias from one RNEA sweep (two passes and
    // no articulated inertias: about a third of ABA's work). The bias goes through qacc.
    const size_t st = d.n_pad;
    float* qacc = d.qacc_.data() + off;
    Lanes r[kernels::kMaxLanesLinks];
    const int nv = e.model().nv();
    if (const std::vector<float>& b0 = e.constant_bias(); !b0.empty()) {
      // The bias is a constant here; the kinetic energy is 1/2 v^T M v.
      const float* v = d.qvel_.data() + off;
      Lanes ke = {};
      for (const Engine::InverseMassEntry& m : e.mass_entries())
        ke += (m.a * kernels::lanes_load(v + m.i * st)) * kernels::lanes_load(v + m.j * st);
      kernels::lanes_store(d.kinetic_.data() + off, 0.5f * ke);
      for (int j = 0; j < nv; ++j) r[j] = kernels::lanes_load(d.qfrc_.data() + off + j * st) - b0[j];
    } else {
      kernels::bias_lanes(e.lanes_model(), d.qpos_.data() + off, d.qvel_.data() + off, qacc, st, d.kinetic_.data() + off);
      for (int j = 0; j < nv; ++j)
        r[j] = kernels::lanes_load(d.qfrc_.data() + off + j * st) - kernels::lanes_load(qacc + j * st);
    }
    Lanes acc[kernels::kMaxLanesLinks] = {};
    for (const Engine::InverseMassEntry& m : e.inverse_mass_entries()) acc[m.i] += m.a * r[m.j];
    for (int i = 0; i < nv; ++i) kernels::lanes_store(qacc + i * st, acc[i]);
    return;
  }
  kernels::aba_lanes(e.lanes_model(), d.qpos_.data() + off, d.qvel_.data() + off, d.qfrc_.data() + off,
                     d.qacc_.data() + off, d.n_pad, e.h_damping(), d.kinetic_.data() + off);
}

void stage_velocities(const Engine& e, BatchData& d, int block) {
  const size_t st = d.n_pad, off = block_offset(block);
  float* v = d.qvel_.data() + off;
  const float* a = d.qacc_.data() + off;
  const float h = static_cast<float>(e.model().timestep);
  for (int j = 0; j < e.model().nv(); ++j)
    kernels::lanes_store(v + j * st, kernels::lanes_load(v + j * st) + h * kernels::lanes_load(a + j * st));
}

kernels::LanesI stage_positions(const Engine& e, BatchData& d, int block, bool enforce_limits) {
  const kernels::ArticulatedModel& m = e.model();
  const size_t st = d.n_pad, off = block_offset(block);
  float* q = d.qpos_.data() + off;
  float* v = d.qvel_.data() + off;
  const float h = static_cast<float>(m.timestep);
  kernels::LanesI ok = kernels::LanesI{} == 0;
  for (int j = 0; j < m.nv(); ++j) {
    Lanes vj = kernels::lanes_load(v + j * st);
    Lanes qj = kernels::lanes_load(q + j * st) + h * vj;
    if (enforce_limits && m.limited[j]) {
      const Lanes lo = kernels::lanes_splat(static_cast<float>(m.range_lo[j]));
      const Lanes hi = kernels::lanes_splat(static_cast<float>(m.range_hi[j]));
      const auto below = qj < lo, above = qj > hi;
      vj = below ? (vj > 0.0f ? vj : Lanes{}) : vj;
      vj = above ? (vj < 0.0f ? vj : Lanes{}) : vj;
      qj = below ? lo : (above ? hi : qj);
    }
    ok = ok & ((qj - qj) == 0.0f) & ((vj - vj) == 0.0f);
    kernels::lanes_store(v + j * st, vj);
    kernels::lanes_store(q + j * st, qj);
  }
  return ok;
}

void stage_collision(const Engine& e, BatchData& d, int block, ContactScratch& scratch) {
  const kernels::profile::Region region("arm.collision");
  const int nv = e.model().nv();
  const size_t off = block_offset(block);
  const float* top = d.ntop > 0 ? d.top_offset_.data() + off : nullptr;
  collide_block(e.model(), e.lanes_model(), e.contact_model(), e.contact, d.qpos_.data() + off, top, d.n_pad,
                d.lambda_.data() + off, d.contact_dist_.data() + off, scratch);
  if (scratch.n_active == 0) return;
  compact_contacts(scratch, nv, d.lambda_.data() + off, d.n_pad);
  thread_local std::vector<Lanes> A_inv;
  A_inv.resize(size_t(nv) * nv);
  effective_masses(scratch, nv, e.block_inverse_mass(d, block, A_inv.data()));
}

void stage_constraints(const Engine& e, BatchData& d, int b, int nb, const ContactScratch* scratch, bool with_bias) {
  const int nv = e.model().nv();
  const float h = static_cast<float>(e.model().timestep);
  const float* q[2] = {};
  float *v[2] = {}, *lambda[2] = {};
  for (int i = 0; i < nb; ++i) {
    const size_t off = block_offset(b + i);
    q[i] = d.qpos_.data() + off;
    v[i] = d.qvel_.data() + off;
    lambda[i] = reinterpret_cast<float*>(const_cast<Lanes*>(scratch[i].slot_lambda.data()));
    if (with_bias && scratch[i].n_active > 0) warm_start_block(scratch[i], nv, lambda[i], d.n_pad, v[i]);
  }
  const bool both = nb == 2 && scratch[0].n_active > 0 && scratch[1].n_active > 0;
  const int passes = with_bias ? e.contact.iterations : e.contact.relax_iterations;
  for (int it = 0; it < passes; ++it) {
    if (both) {
      solve_blocks(scratch[0], scratch[1], e.contact, nv, h, with_bias, q, lambda, d.n_pad, v);
      continue;
    }
    for (int i = 0; i < nb; ++i)
      if (scratch[i].n_active > 0) solve_block(scratch[i], e.contact, nv, h, with_bias, q[i], lambda[i], d.n_pad, v[i]);
  }
}

void stage_checks(const Engine& e, BatchData& d, int block, kernels::LanesI finite) {
  const size_t off = block_offset(block);
  const auto ok = (kernels::lanes_load(d.kinetic_.data() + off) <= e.max_kinetic_energy) & finite;  // false for NaN
  for (int l = 0; l < kLanes; ++l)
    if (!ok[l]) d.blown[off + l] = 1;
}

}  // namespace qmp::sim::articulated
