// The contact engine's float lanes (collide_unit, solve_block, Engine::block_step_contact)
// against their plain double twin (sim/articulated/contact_reference.hpp), one instance at a
// time, on random states in and near contact: the manipulation scene (the hand at the door's
// and the drawer's handles and faces and on the table, fingers half open, random velocities,
// controls and placements) and a small scene with every other narrow-phase pair and rotating
// boxes. 64 instances, four lane blocks with a different state in every lane; one control step
// (5 substeps) from the same state, then a warm-started second step. The contacts' J rows and
// distances are compared pair by pair first (the float rows from collide_unit); a step whose
// contact the float narrow phase legitimately put elsewhere (non-unique points on the hinged door
// or crate) is counted and left out; separated boxes' distances must match (both sides exact).
// The door and the drawer are drawn at, near and past their stops, so their soft limit rows
// (MuJoCo's law) are compared too. A ball sunk deep in the floor checks the cap on the push-out speed. And the twin's own check:
// with contacts off it is the contact-free engine step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "kernels/articulated/reference.hpp"
#include "sim/articulated/contact_reference.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/mjcf/mjcf.hpp"

namespace qmp::sim::articulated {
namespace {

constexpr int kSubsteps = 5;  // one env step of the manipulation scene: 5 x 2.5 ms
constexpr int kN = 64;        // four lane blocks

// Every narrow-phase pair the manipulation scene lacks (plane-sphere, plane-capsule, sphere-box,
// sphere-capsule... ) and boxes that rotate about two axes: a hinged capsule arm with a ball
// sliding at its end; a crate on x, y, z slides with a spin and a tilt hinge; a floor and a
// turned block welded to the world in its own top-level body (so the per-instance offsets move a
// world geom too). One pair is frictionless (condim 1).
const char* kMixedPairs = R"(
<mujoco model="mixed_pairs">
  <option timestep="0.0025" gravity="0 0 -9.81"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="stand" pos="0.32 0 0.06">  <!-- no joint: a world geom that the top offsets move -->
      <geom name="block" type="box" size="0.06 0.08 0.06" euler="0 0 0.3"/>
    </body>
    <body name="arm" pos="0 0 0.15">
      <joint name="swing" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.3"/>
      <body name="slider" pos="0.2 0 0">
        <joint name="extend" type="slide" axis="1 0 0" damping="2" range="-0.05 0.08" limited="true"/>
        <geom name="ball" type="sphere" size="0.03" mass="0.2"/>
      </body>
    </body>
    <body name="crate_x" pos="0.1 -0.2 0.05">
      <joint name="crate_x" type="slide" axis="1 0 0" damping="1"/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="crate_y">
        <joint name="crate_y" type="slide" axis="0 1 0" damping="1"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
        <body name="crate_z">
          <joint name="crate_z" type="slide" axis="0 0 1"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
          <body name="crate_spin">
            <joint name="spin" type="hinge" axis="0 0 1" damping="0.01"/>
            <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
            <body name="crate">
              <joint name="tilt" type="hinge" axis="1 0 0" damping="0.01"/>
              <geom name="crate" type="box" size="0.05 0.03 0.04" mass="0.5"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="swing" joint="swing" gear="1"/>
    <motor name="crate_x" joint="crate_x" gear="1"/>
    <motor name="crate_y" joint="crate_y" gear="1"/>
    <position name="crate_z" joint="crate_z" kp="300"/>
  </actuator>
  <contact>
    <pair geom1="floor" geom2="rod"/>
    <pair geom1="ball" geom2="floor" friction="0.8"/>
    <pair geom1="floor" geom2="crate" friction="0.6"/>
    <pair geom1="block" geom2="ball"/>
    <pair geom1="rod" geom2="block"/>
    <pair geom1="crate" geom2="block" friction="0.4"/>
    <pair geom1="ball" geom2="crate"/>
    <pair geom1="rod" geom2="crate" condim="1"/>
  </contact>
</mujoco>)";

std::string door_drawer_path() { return std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"; }

int joint_index(const kernels::ArticulatedModel& m, const std::string& name) {
  for (int j = 0; j < m.nv(); ++j)
    if (m.joint_name[j] == name) return j;
  throw std::out_of_range("no joint " + name);
}

// One instance's full state, in double.
struct State {
  std::vector<double> q, v, ctrl, top, lambda;
};

// Every joint at 0 and still, no control, every top-level body in its MJCF place, no impulses.
State zero_state(const kernels::ArticulatedModel& m) {
  return {std::vector<double>(m.nq(), 0.0), std::vector<double>(m.nv(), 0.0), std::vector<double>(m.nu, 0.0),
          std::vector<double>(3 * m.ntop, 0.0), std::vector<double>(3 * (m.npair + reference::soft_limit_rows(m)), 0.0)};
}

// Instance i of d, float values read exactly into double.
State read_state(const BatchData& d, int i) {
  State s;
  const size_t np = d.n_pad;
  for (int j = 0; j < d.nq; ++j) s.q.push_back(d.qpos_[j * np + i]);
  for (int j = 0; j < d.nv; ++j) s.v.push_back(d.qvel_[j * np + i]);
  for (int k = 0; k < d.nu; ++k) s.ctrl.push_back(d.ctrl_[k * np + i]);
  for (int r = 0; r < 3 * d.ntop; ++r) s.top.push_back(d.top_offset_[r * np + i]);
  for (int r = 0; r < 3 * d.nsolver_pairs; ++r) s.lambda.push_back(d.lambda_[r * np + i]);
  return s;
}

// Writes a drawn state into instance i (the float engine rounds it; read_state gives the twin
// the rounded values).
void write_state(BatchData& d, int i, const State& s) {
  d.set_state(i, s.q, s.v);
  d.set_ctrl(i, s.ctrl);
  for (int t = 0; t < d.ntop; ++t)
    d.set_top_offset(i, t, float(s.top[3 * t]), float(s.top[3 * t + 1]), float(s.top[3 * t + 2]));
}

// Worst error of a against b relative to b's largest entry (at least floor): the float engine's
// rounding is relative to the magnitudes it adds up.
double relative_error(const std::vector<double>& a, const std::vector<double>& b, double floor) {
  double err = 0, scale = floor;
  for (size_t k = 0; k < b.size(); ++k) {
    err = std::max(err, std::abs(a[k] - b[k]));
    scale = std::max(scale, std::abs(b[k]));
  }
  return err / scale;
}

// Worst relative errors of qpos, qvel and lambda over a set of instance steps.
struct Errors {
  double q = 0, v = 0, lambda = 0;
  void add(const Errors& e) { q = std::max(q, e.q), v = std::max(v, e.v), lambda = std::max(lambda, e.lambda); }
};

struct Worst {
  Errors away, at_switch;  // steps whose solver passes all stayed clear of separation 0, and the others
  double dist = 0, jacobian = 0;
  int instances = 0, compared = 0, in_contact = 0, penetrating = 0, switching = 0, other_point = 0,
      unconverged_boxes = 0, with_limit = 0, past_stop = 0;  // soft limit rows: any, one past its stop
  void add(const Worst& w) {
    away.add(w.away), at_switch.add(w.at_switch);
    dist = std::max(dist, w.dist), jacobian = std::max(jacobian, w.jacobian);
    instances += w.instances, compared += w.compared, in_contact += w.in_contact, penetrating += w.penetrating;
    switching += w.switching, other_point += w.other_point, unconverged_boxes += w.unconverged_boxes;
    with_limit += w.with_limit, past_stop += w.past_stop;
  }
  void print(const char* what) const {
    std::printf("%s: %d instance steps, %d compared (%d in contact, %d penetrating, %d at the soft step's switch); "
                "left out: %d where the float narrow phase took another equally right point, %d with unconverged "
                "separated boxes\n  worst relative error qpos %.3g qvel %.3g lambda %.3g (at the switch: %.3g %.3g "
                "%.3g); worst |J| error %.3g, |dist| error %.3g m\n  soft limit rows in %d compared steps, past the "
                "stop in %d\n",
                what, instances, compared, in_contact, penetrating, switching, other_point, unconverged_boxes, away.q,
                away.v, away.lambda, at_switch.q, at_switch.v, at_switch.lambda, jacobian, dist, with_limit, past_stop);
  }
};

// Tolerances on each vector's worst error relative to its largest entry (with a floor, so that a
// state at rest does not ask for relative accuracy of nothing: 0.1 m or rad for qpos, 0.01 m/s for
// qvel, 1e-3 N s, about the hand's weight over one substep, for lambda), measured (the printed
// worst errors) and set a few times above them. Contact-free, the float engine is good to a few
// float roundings (measured 1.3e-7, 3.7e-6). With contacts:
//   - a speculative contact's separation s = s0 + J_n (q - q0) is a difference of terms of size
//     |J_n| |q| (about 0.7 m here), so float holds it to about 4e-8 m, and its bias s / h turns
//     that into 2e-5 m/s: an impulse error of about 1e-5 N s on the 1 kg hand, 1e-3 of a light
//     touch (measured worst: qpos 6e-6, qvel 1.3e-4, lambda 2e-3; with the draws past the
//     limits' stops, 5.1e-4 in qvel: the door pushed by both claws, its hinge's lever arms in float);
//   - the soft step is discontinuous at separation 0 (apart: speculative, mass scale 1; touching:
//     the spring, mass scale 0.97 and impulse scale 0.03), and a speculative contact lands its
//     bodies on 0, so when a pass sees |s| < 1e-6 m (25 float roundings of s) rounding picks the
//     branch: a few % of one pass's impulse, more in the friction that follows from it (measured
//     worst, in 5-8% of the steps: qpos 1.2e-4, qvel 3.5e-2, lambda 0.14).
// A soft limit row is continuous at its stop (contact.hpp), so its steps are held to the first bound.
// J and the distance are compared per pair (the rows to 1e-5, about 100 float roundings of a lever
// arm; the distance to 1e-5 m).
struct Tolerance {
  double q, v, lambda;
};
constexpr Tolerance kContactFree{1e-6, 2e-5, 0}, kAway{2e-5, 1.5e-3, 5e-3}, kAtSwitch{1e-3, 0.1, 0.3};
constexpr double kSwitchBand = 1e-6;  // m
constexpr double kTolDist = 1e-5, kTolJacobian = 1e-5, kTolJacobianSeparatedBoxes = 1e-4;
constexpr double kFloorQ = 0.1, kFloorV = 0.01, kFloorLambda = 1e-3;

// The float lanes' Jacobian rows (3 x nv per pair, empty where not in contact) of every instance,
// from collide_unit on each unit of lane blocks of d (on a copy of the impulses, which it zeroes).
std::vector<std::vector<std::vector<double>>> float_jacobians(const Engine& engine, const BatchData& d) {
  const kernels::ArticulatedModel& m = engine.model();
  const int nv = m.nv();
  const ContactModel cm(m);
  UnitContacts unit;
  std::vector<float> lambda(d.lambda_.data(), d.lambda_.data() + d.lambda_.size());
  std::vector<std::vector<std::vector<double>>> out(d.n, std::vector<std::vector<double>>(m.npair));
  const int nblock = d.n_pad / kernels::kLanes;
  for (int b = 0; b < nblock; b += kContactUnitBlocks) {
    const int nb = std::min(kContactUnitBlocks, nblock - b), first = b * kernels::kLanes;
    collide_unit(m, engine.lanes_model(), cm, engine.contact, nb, first, d.qpos_.data(),
                 d.ntop > 0 ? d.top_offset_.data() : nullptr, d.n_pad, lambda.data(), nullptr, nullptr, nullptr, unit);
    for (int i = 0; i < unit.n_inst && first + i < d.n; ++i)
      for (int k = 0; k < unit.count[i]; ++k) {
        const int ref = unit.ref[size_t(i) * unit.npair + k], g = ref / kernels::kLanes, l = ref % kernels::kLanes;
        EXPECT_EQ(unit.group_column[size_t(g) * kernels::kLanes + l], first + i);
        std::vector<double>& J = out[first + i][unit.group_pair[g]];
        for (int r = 0; r < 3; ++r)
          for (int j = 0; j < nv; ++j) J.push_back(unit.rows[(size_t(g) * 3 + r) * nv + j][l]);
      }
  }
  return out;
}

// The largest entry difference of two Jacobians (a missing one counts as zeros).
double jacobian_error(std::vector<double> a, std::vector<double> b) {
  a.resize(std::max(a.size(), b.size()), 0.0);
  b.resize(a.size(), 0.0);
  double err = 0;
  for (size_t k = 0; k < a.size(); ++k) err = std::max(err, std::abs(a[k] - b[k]));
  return err;
}

// Steps the engine and the twin from the same states (one control step, then a second one
// warm-started from the engine's impulses) and compares every instance whose contacts both
// built alike: an instance is left out (and counted) when, for some pair in contact, the float
// narrow phase took another of several equally right contact points (a face on a face: the
// reference flags these) and that moves a hinge's lever arm in J. A separated-box distance off
// the twin's is counted as unconverged (the bound is 0). Any other difference in J or in the
// distance fails.
Worst compare_with_twin(const Engine& engine, const std::vector<State>& drawn) {
  const kernels::ArticulatedModel& m = engine.model();
  BatchData d(engine, kN);
  for (int i = 0; i < kN; ++i) write_state(d, i, drawn[i]);
  Worst worst;
  for (int step = 0; step < 2; ++step) {
    std::vector<State> before(kN);
    for (int i = 0; i < kN; ++i) before[i] = read_state(d, i);
    const auto float_J = float_jacobians(engine, d);
    engine.step(d, true, 1, kSubsteps);
    for (int i = 0; i < kN; ++i) {
      ++worst.instances;
      State twin = before[i];
      const reference::ContactStepReport report = reference::step_contact_reference(
          m, engine.contact, twin.q, twin.v, twin.ctrl, m.ntop > 0 ? twin.top.data() : nullptr, twin.lambda,
          kSubsteps, true);
      bool other_point = false, unconverged = false, penetrating = false;
      for (int p = 0; p < m.npair; ++p) {
        const double dist_twin = report.dist[p], dist_float = d.contact_dist(p, i);
        if (!(std::min(dist_twin, dist_float) < engine.contact.speculative_distance)) continue;
        penetrating |= dist_twin < 0;
        const double ed = std::abs(dist_float - dist_twin);
        const double eJ = jacobian_error(float_J[i][p], report.jacobian[p]);
        const bool boxes = m.geom_type[m.pair_geom1[p]] == kernels::GeomType::kBox &&
                           m.geom_type[m.pair_geom2[p]] == kernels::GeomType::kBox;
        // Separated boxes: the closest point along an edge nearly parallel to a face is a flat
        // minimum (as capsule-box's in the narrow-phase tests), so J there gets a looser bound.
        const bool separated_boxes = boxes && dist_twin > 0;
        const double tol_J = separated_boxes ? kTolJacobianSeparatedBoxes : kTolJacobian;
        if (separated_boxes && ed > kTolDist) {
          unconverged = true;
        } else if (eJ > tol_J && (!report.pos_unique[p] || !report.normal_unique[p])) {
          other_point = true;
        } else {
          EXPECT_LE(ed, kTolDist) << "step " << step << " instance " << i << " pair " << p;
          EXPECT_LE(eJ, tol_J) << "step " << step << " instance " << i << " pair " << p;
          worst.dist = std::max(worst.dist, ed);
          worst.jacobian = std::max(worst.jacobian, eJ);
        }
      }
      worst.other_point += other_point && !unconverged;
      worst.unconverged_boxes += unconverged;
      if (other_point || unconverged) continue;
      ++worst.compared;
      worst.in_contact += report.n_active > 0;
      worst.penetrating += penetrating;
      worst.with_limit += report.n_limit_rows > 0;
      worst.past_stop += report.limit_past_stop;
      const State after = read_state(d, i);
      const double eq = relative_error(after.q, twin.q, kFloorQ), ev = relative_error(after.v, twin.v, kFloorV);
      const double el = relative_error(after.lambda, twin.lambda, kFloorLambda);
      const bool switching = report.closest_to_touching < kSwitchBand;
      worst.switching += switching;
      const Tolerance& tol = switching ? kAtSwitch : kAway;
      (switching ? worst.at_switch : worst.away).add({eq, ev, el});
      EXPECT_LE(eq, tol.q) << "step " << step << " instance " << i;
      EXPECT_LE(ev, tol.v) << "step " << step << " instance " << i;
      EXPECT_LE(el, tol.lambda) << "step " << step << " instance " << i;
      // The impulses the twin leaves are in the friction cone with a pushing normal.
      for (int p = 0; p < m.npair; ++p) {
        const double* l = &twin.lambda[3 * p];
        EXPECT_GE(l[0], 0.0);
        EXPECT_LE(std::hypot(l[1], l[2]), m.pair_friction[p] * l[0] * (1 + 1e-12) + 1e-15);
      }
    }
  }
  return worst;
}

// Whether a drawn state penetrates no pair deeper than the engine lets contacts sink (2 mm in
// contact_test's resting cube; 5 mm allows for a hand pushed hard): deeper starts are states the
// engine never reaches, where a single contact point stands for a whole face.
bool shallow(const kernels::ArticulatedModel& m, const State& s) {
  State probe = s;
  probe.lambda.assign(3 * (m.npair + reference::soft_limit_rows(m)), 0.0);
  const auto report = reference::step_contact_reference(m, ContactOptions{}, probe.q, probe.v, probe.ctrl,
                                                        m.ntop > 0 ? probe.top.data() : nullptr, probe.lambda, 0, true);
  for (double dist : report.dist)
    if (dist < -0.005) return false;
  return true;
}

// The manipulation scene, drawn as the env places it (door and drawer offsets within the tasks'
// ranges) with the hand's tool centre within 3 cm of a handle or a face, or on the table, or
// (one in eight) away from everything.
std::vector<State> draw_manipulation(const kernels::ArticulatedModel& m, std::mt19937& g) {
  std::uniform_real_distribution<double> u(0, 1);
  auto range = [&](double lo, double hi) { return lo + (hi - lo) * u(g); };
  const int hx = joint_index(m, "hand_x"), hy = joint_index(m, "hand_y"), hz = joint_index(m, "hand_z");
  const int fr = joint_index(m, "finger_r"), fl = joint_index(m, "finger_l");
  const int door = joint_index(m, "door_hinge"), drawer = joint_index(m, "drawer_slide");
  const int top_door = m.top_id("door"), top_drawer = m.top_id("drawer");
  const int door_handle = m.site_id("door_handle"), drawer_handle = m.site_id("drawer_handle");
  kernels::RefData rd(m);
  std::vector<State> out(kN);
  for (State& s : out) do {  // redrawn until shallow
    s = zero_state(m);
    s.top[3 * top_door] = range(0.0, 0.1);  // door x in [-0.1, 0], y in [0.85, 0.95]
    s.top[3 * top_door + 1] = range(-0.05, 0.05);
    s.top[3 * top_drawer] = range(-0.1, 0.0);  // drawer x in [0.3, 0.4]
    // Closed (the tasks' start), or up to 5 mrad / 3 mm past a stop (where a push or a pull holds
    // them: the soft limits' law), or anywhere.
    const double door_at = u(g), drawer_at = u(g);
    s.q[door] = door_at < 0.25 ? 0.0 : door_at < 0.35 ? range(0.0, 0.005) : door_at < 0.45 ? range(-2.005, -2.0) : range(-2.0, 0.0);
    s.q[drawer] = drawer_at < 0.25 ? 0.0 : drawer_at < 0.35 ? range(0.0, 0.003) : drawer_at < 0.45 ? range(-0.163, -0.16)
                                                                                                     : range(-0.16, 0.0);
    kernels::forward_kinematics(m, rd, s.q);
    auto site_world = [&](int site, int top) {
      kernels::spatial::Vec3 x = kernels::site_position(m, rd, site);
      for (int k = 0; k < 3; ++k) x[k] += s.top[3 * top + k];
      return x;
    };
    kernels::spatial::Vec3 tcp;
    const int where = int(8 * u(g));
    if (where <= 1) {
      tcp = site_world(door_handle, top_door);
    } else if (where == 2) {  // on the door panel, beside the handle
      tcp = site_world(door_handle, top_door);
      tcp[0] -= 0.1 * std::cos(s.q[door]) + 0.09 * std::sin(s.q[door]);  // toward the hinge and the panel
      tcp[1] -= 0.1 * std::sin(s.q[door]) - 0.09 * std::cos(s.q[door]);
    } else if (where <= 4) {
      tcp = site_world(drawer_handle, top_drawer);
    } else if (where == 5) {  // against the drawer's front, above the handle
      tcp = site_world(drawer_handle, top_drawer);
      tcp[1] += 0.05;
      tcp[2] += 0.04;
    } else if (where == 6) {  // fingertips on the table
      tcp = {range(-0.3, 0.2), range(0.4, 0.7), 0.0};
    } else {  // in the air
      tcp = {range(-0.3, 0.2), range(0.3, 0.5), 0.3};
    }
    // The hand is 4.5 cm above its tool centre (door_drawer.xml).
    s.q[hx] = tcp[0] + range(-0.03, 0.03);
    s.q[hy] = tcp[1] + range(-0.03, 0.03);
    s.q[hz] = tcp[2] + 0.045 + range(-0.02, 0.03);
    s.q[fr] = range(0.0, 0.04);
    s.q[fl] = range(-0.03, 0.0);
    for (int j : {hx, hy, hz}) s.v[j] = range(-0.3, 0.3);
    for (int j : {fr, fl}) s.v[j] = range(-0.1, 0.1);
    s.v[door] = range(-0.5, 0.5);
    s.v[drawer] = range(-0.2, 0.2);
    // Servo targets within 2 cm of the hand (the env's per-step move), and a grip command.
    for (int k = 0; k < 3; ++k) s.ctrl[m.actuator_id(k == 0 ? "hand_x" : k == 1 ? "hand_y" : "hand_z")] =
        s.q[k == 0 ? hx : k == 1 ? hy : hz] + range(-0.02, 0.02);
    const double grip = range(-1.0, 1.0);
    s.ctrl[m.actuator_id("finger_r")] = grip;
    s.ctrl[m.actuator_id("finger_l")] = -grip;
  } while (!shallow(m, s));
  return out;
}

// The mixed scene: the arm swung low or onto the block, the crate turned and tilted at the floor,
// the block, the ball or the rod.
std::vector<State> draw_mixed(const kernels::ArticulatedModel& m, std::mt19937& g) {
  std::uniform_real_distribution<double> u(0, 1);
  auto range = [&](double lo, double hi) { return lo + (hi - lo) * u(g); };
  const int swing = joint_index(m, "swing"), extend = joint_index(m, "extend");
  const int cx = joint_index(m, "crate_x"), cy = joint_index(m, "crate_y"), cz = joint_index(m, "crate_z");
  const int spin = joint_index(m, "spin"), tilt = joint_index(m, "tilt");
  const double crate0[3] = {0.1, -0.2, 0.05};  // crate_x's pos
  std::vector<State> out(kN);
  for (State& s : out) do {  // redrawn until shallow
    s = zero_state(m);
    for (double& o : s.top) o = range(-0.01, 0.01);
    s.q[swing] = range(-0.2, 0.8);  // 0.6: the ball at the floor
    s.q[extend] = range(-0.05, 0.08);
    // The crate's centre near the floor (z 0.03..0.06), the block, the ball or the rod.
    const double targets[4][3] = {{range(-0.2, 0.2), range(-0.3, 0.3), 0.045}, {0.32, range(-0.17, 0.17), 0.1},
                                  {0.2 + s.q[extend] + 0.07, 0.0, 0.15 - 0.25 * std::sin(s.q[swing])},
                                  {0.1, 0.06, 0.15 - 0.1 * std::sin(s.q[swing])}};
    const double* t = targets[int(4 * u(g))];
    s.q[cx] = t[0] - crate0[0] + range(-0.02, 0.02);
    s.q[cy] = t[1] - crate0[1] + range(-0.02, 0.02);
    s.q[cz] = t[2] - crate0[2] + range(-0.02, 0.02);
    s.q[spin] = range(-3.2, 3.2);
    s.q[tilt] = u(g) < 0.3 ? 0.0 : range(-0.6, 0.6);
    for (int j = 0; j < m.nv(); ++j) s.v[j] = range(-0.5, 0.5);
    s.ctrl[m.actuator_id("swing")] = range(-2, 2);
    s.ctrl[m.actuator_id("crate_x")] = range(-5, 5);
    s.ctrl[m.actuator_id("crate_y")] = range(-5, 5);
    s.ctrl[m.actuator_id("crate_z")] = s.q[cz] + range(-0.02, 0.02);
  } while (!shallow(m, s));
  return out;
}

Worst check_scene(const Engine& engine, const std::function<std::vector<State>(std::mt19937&)>& draw,
                 const char* name, int rounds) {
  std::mt19937 g(17);
  Worst total;
  for (int round = 0; round < rounds; ++round) total.add(compare_with_twin(engine, draw(g)));
  total.print(name);
  // Most compared draws must touch or nearly touch, so the comparison cannot pass on free flight.
  EXPECT_GE(total.compared, total.instances / 2);
  EXPECT_GE(total.in_contact, total.compared / 2);
  EXPECT_GE(total.penetrating, total.compared / 8);
  EXPECT_LT(total.in_contact, total.compared) << "some draws should be apart";
  // Separated boxes get their exact closest points (box_box_closest): a distance off the twin's
  // is a failure. Equally right points (a face on a face, nearly parallel faces) are left out
  // above; the bound is the measured count (door_drawer 99, mixed 40 of 1024) with some room.
  EXPECT_EQ(total.unconverged_boxes, 0);
  EXPECT_LE(total.other_point, total.instances / 8);
  EXPECT_LE(total.switching, total.compared / 4) << "the loose tolerance must stay the exception";
  return total;
}

TEST(ContactReference, ManipulationSceneMatchesTheTwin) {
  const Engine engine(mjcf::load_mjcf_file(door_drawer_path()));
  const Worst total =
      check_scene(engine, [&](std::mt19937& g) { return draw_manipulation(engine.model(), g); }, "door_drawer", 8);
  // The door's and the drawer's soft limits, held past their stops in some of the steps.
  EXPECT_GE(total.past_stop, total.compared / 8);
}

TEST(ContactReference, MixedPairsMatchTheTwin) {
  const Engine engine(mjcf::load_mjcf_string(kMixedPairs, "mixed_pairs"));
  const Worst total = check_scene(engine, [&](std::mt19937& g) { return draw_mixed(engine.model(), g); }, "mixed pairs", 8);
  EXPECT_GT(total.with_limit, 0) << "the ball's slide (unactuated) has a soft limit";
}

// The float engine regroups a unit's contacts by how many each instance has (pack_contacts) and
// gathers the narrow phase's candidates across its blocks (collide_unit), so an instance shares
// lanes with different neighbours depending on the batch. Its step must not depend on that:
// the same draws in reversed columns, over several units and on 2 threads, give every instance
// bit for bit the same state and impulses after three control steps.
void expect_column_independent(const Engine& engine, const std::function<std::vector<State>(std::mt19937&)>& draw) {
  std::mt19937 g(23);
  std::vector<State> drawn;
  // 320 instances: 20 lane blocks, a full unit and a partial one.
  static_assert(5 * kN / kernels::kLanes > kContactUnitBlocks && 5 * kN / kernels::kLanes < 2 * kContactUnitBlocks);
  for (int k = 0; k < 5; ++k) {
    const std::vector<State> more = draw(g);
    drawn.insert(drawn.end(), more.begin(), more.end());
  }
  const int n = static_cast<int>(drawn.size());
  BatchData a(engine, n), b(engine, n);
  for (int i = 0; i < n; ++i) {
    write_state(a, i, drawn[i]);
    write_state(b, n - 1 - i, drawn[i]);
  }
  for (int step = 0; step < 3; ++step) {
    engine.step(a, true, 1, kSubsteps);
    engine.step(b, true, 2, kSubsteps);
  }
  int differ = 0;
  for (int i = 0; i < n; ++i) {
    const State sa = read_state(a, i), sb = read_state(b, n - 1 - i);
    differ += sa.q != sb.q || sa.v != sb.v || sa.lambda != sb.lambda;
  }
  EXPECT_EQ(differ, 0) << "of " << n << " instances";
  double impulse = 0;  // the draws must be in contact for this to mean anything
  for (float x : std::vector<float>(a.lambda_.data(), a.lambda_.data() + a.lambda_.size())) impulse += std::abs(x);
  EXPECT_GT(impulse, 0.0);
}

TEST(ContactReference, AnInstancesStepDoesNotDependOnItsColumn) {
  const Engine door_drawer(mjcf::load_mjcf_file(door_drawer_path()));
  expect_column_independent(door_drawer, [&](std::mt19937& g) { return draw_manipulation(door_drawer.model(), g); });
  const Engine mixed(mjcf::load_mjcf_string(kMixedPairs, "mixed_pairs"));
  expect_column_independent(mixed, [&](std::mt19937& g) { return draw_mixed(mixed.model(), g); });
}

// A 20 cm ball on a vertical slide sunk 11-19 cm into the floor: deep enough that the soft push
// out (separation x 29 /s) passes max_push_velocity (3 m/s), which the shallow draws never reach.
const char* kSunkBall = R"(
<mujoco model="sunk_ball">
  <option timestep="0.0025" gravity="0 0 -9.81"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="ball"><joint name="z" type="slide" axis="0 0 1"/><geom name="ball" size="0.2" mass="2"/></body>
  </worldbody>
  <contact><pair geom1="floor" geom2="ball"/></contact>
</mujoco>)";

TEST(ContactReference, DeepPenetrationIsPushedOutAtTheCappedSpeed) {
  const Engine engine(mjcf::load_mjcf_string(kSunkBall, "sunk_ball"));
  const kernels::ArticulatedModel& m = engine.model();
  std::mt19937 g(29);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<State> drawn(kN, zero_state(m));
  for (State& s : drawn) {
    s.q[0] = 0.2 - (0.11 + 0.08 * u(g));
    s.v[0] = -0.5 + u(g);
  }
  const Worst w = compare_with_twin(engine, drawn);
  w.print("sunk ball");
  EXPECT_EQ(w.compared, w.instances);
  EXPECT_EQ(w.in_contact, w.instances);
}

// With contacts off the twin is the contact-free step: n_steps double reference steps
// (kernels::step_reference, ABA where the twin solves with CRBA) to double rounding, and the
// float engine's contact-free path to float tolerance; the impulses are left alone.
TEST(ContactReference, WithContactsOffTheTwinIsTheContactFreeStep) {
  Engine engine(mjcf::load_mjcf_file(door_drawer_path()));
  engine.contact.enabled = false;
  const kernels::ArticulatedModel& m = engine.model();
  std::mt19937 g(23);
  const std::vector<State> drawn = draw_manipulation(m, g);
  BatchData d(engine, kN);
  for (int i = 0; i < kN; ++i) write_state(d, i, drawn[i]);
  std::vector<State> before(kN);
  for (int i = 0; i < kN; ++i) before[i] = read_state(d, i);
  engine.step(d, true, 1, kSubsteps);
  kernels::RefData rd(m);
  double worst_ref = 0, worst_float_q = 0, worst_float_v = 0;
  for (int i = 0; i < kN; ++i) {
    State twin = before[i], plain = before[i];
    twin.lambda.assign(3 * (m.npair + reference::soft_limit_rows(m)), 0.5);
    reference::step_contact_reference(m, engine.contact, twin.q, twin.v, twin.ctrl, twin.top.data(), twin.lambda,
                                      kSubsteps, true);
    for (double l : twin.lambda) EXPECT_EQ(l, 0.5);
    for (int k = 0; k < kSubsteps; ++k) kernels::step_reference(m, rd, plain.q, plain.v, plain.ctrl, true);
    worst_ref = std::max({worst_ref, relative_error(twin.q, plain.q, kFloorQ), relative_error(twin.v, plain.v, kFloorV)});
    const State after = read_state(d, i);
    worst_float_q = std::max(worst_float_q, relative_error(after.q, twin.q, kFloorQ));
    worst_float_v = std::max(worst_float_v, relative_error(after.v, twin.v, kFloorV));
  }
  std::printf("contacts off: twin vs step_reference %.3g, float engine vs twin: qpos %.3g qvel %.3g (relative)\n",
              worst_ref, worst_float_q, worst_float_v);
  EXPECT_LE(worst_ref, 1e-11);
  EXPECT_LE(worst_float_q, kContactFree.q);
  EXPECT_LE(worst_float_v, kContactFree.v);
}

}  // namespace
}  // namespace qmp::sim::articulated
