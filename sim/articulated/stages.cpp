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
      const auto stop = kernels::lanes_load(d.limit_row_.data() + j * st + off) == 0.0f;
      const auto below = (qj < lo) & stop, above = (qj > hi) & stop;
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

void stage_collision(const Engine& e, BatchData& d, int first_block, int nb, UnitContacts& unit, float horizon,
                     bool enforce_limits) {
  const kernels::profile::Region region("arm.collision");
  const int first_column = int(block_offset(first_block));
  const float* top = d.ntop > 0 ? d.top_offset_.data() : nullptr;
  collide_unit(e.model(), e.lanes_model(), e.contact_model(), e.contact, nb, first_column, d.qpos_.data(), top, d.n_pad, d.lambda_.data(), d.impulses_live.data(), d.contact_dist_.data(),
               d.distances_live.data(), unit);
  const ContactModel& cm = e.contact_model();
  if (cm.nlimit() > 0)
    collect_limits(cm, e.contact.soft_limits && enforce_limits, nb, first_column, d.qpos_.data(), d.qvel_.data(),
                   d.n_pad, horizon, e.contact.speculative_distance, d.lambda_.data(), d.limit_row_.data(), unit);
}

int stage_pack_contacts(const Engine& e, const BatchData& d, int first_block, int nb, const UnitContacts& unit,
                        ContactScratch* solver) {
  const kernels::profile::Region region("arm.collision");
  const int nv = e.model().nv();
  const int n_solver = pack_contacts(unit, nv, d.lambda_.data(), d.n_pad, solver);
  if (n_solver == 0) return 0;
  const size_t nn = size_t(nv) * nv;
  if (e.constant_inverse_mass()) {
    const Lanes* A_inv = e.block_inverse_mass(d, first_block, nullptr);
    for (int v = 0; v < n_solver; ++v) effective_masses(solver[v], nv, A_inv);
    return n_solver;
  }
  // A^-1 depends on q: each block's, then gathered into the solver blocks' lanes (0 where empty).
  thread_local std::vector<Lanes> A_blocks, A_solver;
  A_blocks.resize(nn * nb);
  A_solver.resize(nn);
  for (int b = 0; b < nb; ++b) {
    Lanes* A = A_blocks.data() + nn * b;
    const Lanes* src = e.block_inverse_mass(d, first_block + b, A);
    if (src != A) std::copy_n(src, nn, A);
  }
  const int first_column = int(block_offset(first_block));
  for (int v = 0; v < n_solver; ++v) {
    for (int l = 0; l < kLanes; ++l) {
      const int c = solver[v].column[l] - first_column;
      for (size_t k = 0; k < nn; ++k) A_solver[k][l] = c < 0 ? 0.0f : A_blocks[nn * (c / kLanes) + k][c % kLanes];
    }
    effective_masses(solver[v], nv, A_solver.data());
  }
  return n_solver;
}

void stage_constraints(const Engine& e, BatchData& d, ContactScratch* solver, int n_solver, bool with_bias) {
  const int nv = e.model().nv();
  const float h = static_cast<float>(e.model().timestep);
  const int passes = with_bias ? e.contact.iterations : e.contact.relax_iterations;
  const size_t st = d.n_pad;
  // A solver block's lanes are scattered instances: q and qvel are gathered into local columns
  // (stride kLanes), and qvel is written back after the passes.
  alignas(64) float q[2][kernels::kMaxLanesLinks * kLanes], v[2][kernels::kMaxLanesLinks * kLanes];
  for (int s0 = 0; s0 < n_solver; s0 += 2) {
    const int nb = std::min(2, n_solver - s0);
    const float* qs[2] = {q[0], q[1]};
    float *vs[2] = {v[0], v[1]}, *lambda[2] = {};
    kernels::LanesI column[2], used[2];
    for (int i = 0; i < nb; ++i) {
      ContactScratch& s = solver[s0 + i];
      if (with_bias && e.contact_model().nlimit() > 0)
        set_limit_laws(e.contact_model(), e.contact, h, d.qpos_.data(), d.qvel_.data(), d.qacc_.data(), st, s);
      for (int l = 0; l < kLanes; ++l) column[i][l] = s.column[l];
      used[i] = column[i] >= 0;
      column[i] = used[i] ? column[i] : kernels::LanesI{};  // empty lanes read column 0, then hold 0
      for (int j = 0; j < nv; ++j) {
        const Lanes qj = kernels::lanes_gather(d.qpos_.data() + size_t(j) * st, column[i]);
        const Lanes vj = kernels::lanes_gather(d.qvel_.data() + size_t(j) * st, column[i]);
        kernels::lanes_store(q[i] + j * kLanes, used[i] ? qj : Lanes{});
        kernels::lanes_store(v[i] + j * kLanes, used[i] ? vj : Lanes{});
      }
      lambda[i] = reinterpret_cast<float*>(const_cast<Lanes*>(s.slot_lambda.data()));
      if (with_bias) warm_start_block(s, nv, lambda[i], kLanes, v[i]);
    }
    for (int it = 0; it < passes; ++it) {
      if (nb == 2)
        solve_blocks(solver[s0], solver[s0 + 1], e.contact, nv, h, with_bias, qs, lambda, kLanes, vs);
      else
        solve_block(solver[s0], e.contact, nv, h, with_bias, q[0], lambda[0], kLanes, v[0]);
    }
    for (int i = 0; i < nb; ++i)
      for (int j = 0; j < nv; ++j)
        kernels::lanes_scatter(d.qvel_.data() + size_t(j) * st, column[i], used[i], kernels::lanes_load(v[i] + j * kLanes));
  }
}

void stage_checks(const Engine& e, BatchData& d, int block, kernels::LanesI finite) {
  const size_t off = block_offset(block);
  const auto ok = (kernels::lanes_load(d.kinetic_.data() + off) <= e.max_kinetic_energy) & finite;  // false for NaN
  for (int l = 0; l < kLanes; ++l)
    if (!ok[l]) d.blown[off + l] = 1;
}

}  // namespace qmp::sim::articulated
