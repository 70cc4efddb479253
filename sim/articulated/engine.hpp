// The batched articulated engine: N instances of one model, stepped together in float with one
// SIMD lane per instance (kernels/articulated/lanes.hpp), threads over blocks of lanes.
//
// Engine holds the constants (loaded once, shared); BatchData holds the per-instance state and
// results as struct-of-arrays. step() runs the named stages of sim/articulated/stages.hpp over
// each block. Without a pair list, each substep is MuJoCo's mj_step with the Euler integrator:
//   forces      qfrc = gear * (gain * clamp(ctrl) + bias_q * gear * q) - damping * qvel
//   dynamics    qacc = (M + h diag(damping))^-1 (qfrc - bias)     (ABA; damping implicit)
//   velocities  qvel += h qacc                                    (semi-implicit Euler)
//   positions   qpos += h qvel, then the joint limits (an inelastic stop; with contacts the
//               unactuated joints' limits are MuJoCo's soft limit instead: contact.hpp)
//   checks      a non-finite state or kinetic energy above max_kinetic_energy flags the lane
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "kernels/articulated/lanes.hpp"
#include "kernels/articulated/model.hpp"
#include "sim/articulated/contact.hpp"

namespace qmp::sim::articulated {

// 64-byte aligned float storage (one lane block per cache line).
struct AlignedFree {
  void operator()(float* p) const;
};
class AlignedFloats {
 public:
  AlignedFloats() = default;
  explicit AlignedFloats(size_t n);
  float* data() { return p_.get(); }
  const float* data() const { return p_.get(); }
  size_t size() const { return n_; }
  float& operator[](size_t i) { return p_.get()[i]; }
  float operator[](size_t i) const { return p_.get()[i]; }

 private:
  std::unique_ptr<float, AlignedFree> p_;
  size_t n_ = 0;
};

class Engine;

// Below this many lane blocks a fork/join costs more than it saves (measured on 2 cores: at
// N = 64 two threads were 10x slower than one), so small batches run on the calling thread.
// The envs on the engine use the same threshold for their per-instance work.
inline constexpr int kMinParallelBlocks = 8;
// With contacts, blocks step in fixed units of this many (engine.cpp): a unit's instances in
// contact are regrouped by their number of contacts for the solver (pack_contacts), and the
// narrow phase's candidates are gathered across its blocks (collide_unit). More blocks per unit
// fill the lanes better; fewer leave more units for the threads to share (16 measured 1.05-1.1x
// faster than 8 at N = 1024 and 4096 in the manipulation scene). Results do not depend on it.
inline constexpr int kContactUnitBlocks = 16;
static_assert(kContactUnitBlocks <= kMaxUnitBlocks);

// With contacts (a model with a pair list, sim/articulated/contact.hpp), one step() call is one
// control step: collision once, then n_steps substeps of forces, dynamics, velocities,
// constraints with bias (warm start, soft contact solve), positions, constraints without bias
// (relax), checks.

// Per-instance state, struct-of-arrays; (rows x n_pad) arrays with instance i in column i.
struct BatchData {
  BatchData(const Engine& engine, int n_env);
  int n = 0;       // instances
  int n_pad = 0;   // n rounded up to kLanes; padding lanes hold a valid resting state
  int nq = 0, nv = 0, nu = 0, nsite = 0, npair = 0, ntop = 0;
  int nsolver_pairs = 0;  // npair and the soft limits' rows (ContactModel::nrow_pairs): lambda_'s pairs
  AlignedFloats qpos_;       // (nq x n_pad)
  AlignedFloats qvel_;       // (nv x n_pad)
  AlignedFloats ctrl_;       // (nu x n_pad)
  AlignedFloats qfrc_;       // (nv x n_pad) actuator + damping force of the last step
  AlignedFloats qacc_;       // (nv x n_pad) acceleration of the last step / forward()
  AlignedFloats site_xpos_;  // (nsite x 3 x n_pad) after site_positions()
  AlignedFloats kinetic_;    // (n_pad) kinetic energy at the start of the last step
  AlignedFloats top_offset_;    // (ntop x 3 x n_pad) per-instance shift of each top-level body from its MJCF place
  AlignedFloats lambda_;        // (nsolver_pairs x 3 x n_pad) contact impulses (normal, tangent 1, tangent 2), warm start
  // (nv x n_pad) 1 where the lane has a soft limit row on the joint this control step
  // (collect_limits), so stage_positions leaves its limit to the solver; 0 elsewhere.
  AlignedFloats limit_row_;
  // (n_pad / kLanes x npair: each block's flags together, so threads stepping different blocks
  // do not share cache lines) 0 where a pair's impulse rows are 0 in every lane of a block, so the
  // collision need not walk them (most pairs touch in no lane of most blocks). Whoever writes a
  // nonzero impulse into lambda_ sets its entry; the collision clears the entries it can.
  std::vector<uint8_t> impulses_live;
  // (n_pad / kLanes x npair) the same for contact_dist_: 0 where the row is +inf in every lane.
  std::vector<uint8_t> distances_live;
  AlignedFloats contact_dist_;  // (npair x n_pad) signed distance of each pair at the last collision (+inf: far)
  std::vector<uint8_t> blown;  // (n_pad) set by step() for lanes that blew up; cleared by set_state

  float& qpos(int j, int i) { return qpos_[size_t(j) * n_pad + i]; }
  float& qvel(int j, int i) { return qvel_[size_t(j) * n_pad + i]; }
  float& ctrl(int k, int i) { return ctrl_[size_t(k) * n_pad + i]; }
  float qacc(int j, int i) const { return qacc_[size_t(j) * n_pad + i]; }
  float site_pos(int s, int k, int i) const { return site_xpos_[(size_t(3 * s + k)) * n_pad + i]; }
  void set_state(int i, std::span<const double> q, std::span<const double> v);
  void set_ctrl(int i, std::span<const double> u);
  // Places top-level body `top` of instance i at its MJCF position + offset; clears its impulses.
  void set_top_offset(int i, int top, float dx, float dy, float dz);
  float contact_dist(int pair, int i) const { return contact_dist_[size_t(pair) * n_pad + i]; }
  float contact_impulse(int pair, int row, int i) const { return lambda_[size_t(3 * pair + row) * n_pad + i]; }
  // The impulse of soft limit row k (ContactModel::limits) of instance i this control step.
  float limit_impulse(int k, int i) const { return lambda_[size_t(3 * (npair + k)) * n_pad + i]; }
};

// Per-instance work a caller runs inside step()'s parallel pass, on each unit (with contacts) or
// block (without) as it is stepped: `before` ahead of its physics (the controls), `after` once
// its physics and sites are done (rewards, observations), while its state is in that core's
// cache, and with no fork/join of their own. Each call covers instances [first, end) (end <= n),
// disjoint from every other call's, on whichever thread steps them: a hook may touch only those
// instances' own data, so that any schedule gives the same results. Either may be empty.
struct InstanceHooks {
  std::function<void(int first, int end)> before, after;
};

class Engine {
 public:
  explicit Engine(kernels::ArticulatedModel model);
  const kernels::ArticulatedModel& model() const { return model_; }
  const kernels::LanesModel& lanes_model() const { return lanes_; }

  // n_steps physics steps of every instance (the stages above). threads: 0 = OpenMP default.
  // Lane blocks are independent, so each thread runs all n_steps on its blocks inside one
  // parallel region (one fork/join per call, and a block stays in L1 across its steps).
  // update_sites: then each block's site positions (as site_positions()) in the same pass, while
  // its state is in cache.
  // hooks (may be null): run on each unit's or block's instances in the same pass.
  void step(BatchData& d, bool enforce_limits = true, int threads = 0, int n_steps = 1, bool update_sites = false,
            const InstanceHooks* hooks = nullptr) const;
  // qacc of the current state without stepping; implicit_damping=false gives the explicit
  // acceleration (M^-1 (qfrc - bias)), as mj_forward reports it.
  void forward(BatchData& d, bool implicit_damping, int threads = 0) const;
  // World positions of every site into d.site_xpos_.
  void site_positions(BatchData& d, int threads = 0) const;
  // The same for block b.
  void block_site_positions(BatchData& d, int b) const;

  // Kinetic energy (J) above which an instance counts as blown up.
  float max_kinetic_energy = 1e5f;
  // The contact solver's settings (used only when the model has a pair list).
  ContactOptions contact;

  // The constants the stages read (stages.hpp).
  const ContactModel& contact_model() const { return contact_model_; }
  const float* h_damping() const { return h_damping_.data(); }  // (nv) h * damping

  // (M + h diag(damping))^-1 at the block's q, (nv x nv) lanes. The model's trees do not couple,
  // so it is block-diagonal per tree; a tree whose block cannot depend on q (one joint, or only
  // slides: fixed axes, so M holds only masses) has its block from construction, the others get
  // ABA solves without gravity or velocity, one column of every such tree per solve.
  // Returns A_inv, or the constant matrix itself when no tree depends on q.
  const kernels::Lanes* block_inverse_mass(const BatchData& d, int b, kernels::Lanes* A_inv) const;
  // When no tree's block depends on q, A^-1's nonzeros (row-major), for qacc = A^-1 (tau - bias).
  struct InverseMassEntry {
    int i, j;
    float a;
  };
  bool constant_inverse_mass() const { return varying_solves_ == 0; }
  const std::vector<InverseMassEntry>& inverse_mass_entries() const { return inv_mass_entries_; }
  // When, besides, no tree's bias depends on the state (Engine() says which trees): the bias
  // (nv) and M's nonzeros without armature (for the kinetic energy); empty otherwise.
  const std::vector<float>& constant_bias() const { return bias_const_; }
  const std::vector<InverseMassEntry>& mass_entries() const { return mass_entries_; }

 private:
  kernels::ArticulatedModel model_;
  kernels::LanesModel lanes_;
  kernels::LanesModel lanes_no_gravity_;  // for the inverse mass
  ContactModel contact_model_;
  std::vector<float> h_damping_;
  std::vector<kernels::Lanes> inv_mass_const_;  // (nv x nv) the constant trees' blocks of A^-1, 0 elsewhere
  std::vector<std::vector<int>> varying_trees_;  // the joints of each tree whose block of A depends on q
  int varying_solves_ = 0;                       // the largest of those trees: ABA solves per block
  std::vector<InverseMassEntry> inv_mass_entries_;  // the nonzeros of inv_mass_const_ (lane 0), row-major
  std::vector<float> bias_const_;                    // (nv) the bias when it cannot depend on the state, else empty
  std::vector<InverseMassEntry> mass_entries_;       // M - diag(armature) nonzeros, with bias_const_
};

}  // namespace qmp::sim::articulated
