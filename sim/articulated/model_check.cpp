#include "sim/articulated/model_check.hpp"

#include <cmath>
#include <string>

#include <fmt/format.h>

namespace qmp::sim::articulated {

namespace {

[[noreturn]] void fail(const std::string& field, const std::string& what) {
  throw ModelError("articulated model: " + field + ": " + what);
}

bool float_finite(double v) { return std::isfinite(static_cast<float>(v)); }

void check_value(const std::string& field, double v, double lo, double hi) {
  const float f = static_cast<float>(v);
  if (!std::isfinite(f) || !(f >= static_cast<float>(lo) && f <= static_cast<float>(hi)))
    fail(field, fmt::format("{} is outside [{}, {}] (in float)", v, lo, hi));
}

template <class Matrix>
void check_finite(const std::string& field, const Matrix& x) {
  for (int k = 0; k < int(x.size()); ++k)
    if (!float_finite(x.data()[k])) fail(field, fmt::format("{} is not finite in float", x.data()[k]));
}

std::string at(const char* field, int i) { return fmt::format("{}[{}]", field, i); }

}  // namespace

void check_model(const kernels::ArticulatedModel& m) {
  const int n = m.nlink;
  if (n < 0 || n > kMaxLinks) fail("nlink", fmt::format("{} links, expected 0 to {}", n, kMaxLinks));
  const auto sized = [&](const char* field, size_t size, int want) {
    if (size != size_t(want)) fail(field, fmt::format("has {} entries, expected {}", size, want));
  };
  sized("parent", m.parent.size(), n);
  sized("X_tree", m.X_tree.size(), n);
  sized("joint_type", m.joint_type.size(), n);
  sized("qpos0", m.qpos0.size(), n);
  sized("inertia", m.inertia.size(), n);
  sized("armature", m.armature.size(), n);
  sized("damping", m.damping.size(), n);
  sized("limited", m.limited.size(), n);
  sized("range_lo", m.range_lo.size(), n);
  sized("range_hi", m.range_hi.size(), n);
  for (int i = 0; i < n; ++i) {
    if (m.parent[i] < -1 || m.parent[i] >= i) fail(at("parent", i), fmt::format("{}, expected -1 to {}", m.parent[i], i - 1));
    check_finite(at("X_tree.E", i), m.X_tree[i].E);
    check_finite(at("X_tree.r", i), m.X_tree[i].r);
    // A link sits at most kMaxBodyDepth body offsets and one joint anchor (each at most
    // sqrt(3) kMaxLength long) from its parent link.
    check_value(at("X_tree.r", i), m.X_tree[i].r.cwiseAbs().maxCoeff(), 0.0, 2.0 * (kMaxBodyDepth + 1) * kMaxLength);
    check_value(at("qpos0", i), std::abs(m.qpos0[i]), 0.0, kMaxJointValue);
    check_value(at("inertia.m", i), m.inertia[i].m, kMinMovingMass, double(kMaxGeoms + kMaxBodies) * kMaxMass);
    check_finite(at("inertia.c", i), m.inertia[i].c);
    check_finite(at("inertia.Ic", i), m.inertia[i].Ic);
    check_value(at("armature", i), m.armature[i], 0.0, kMaxArmature);
    check_value(at("damping", i), m.damping[i], 0.0, kMaxDamping);
    check_value(at("range_lo", i), std::abs(m.range_lo[i]), 0.0, kMaxJointValue);
    check_value(at("range_hi", i), std::abs(m.range_hi[i]), 0.0, kMaxJointValue);
    if (m.limited[i] && !(m.range_lo[i] < m.range_hi[i]))
      fail(at("range", i), fmt::format("[{}, {}], expected lower < upper", m.range_lo[i], m.range_hi[i]));
  }
  if (m.nsite < 0 || m.nsite > kMaxSites) fail("nsite", fmt::format("{}, expected 0 to {}", m.nsite, kMaxSites));
  sized("site_link", m.site_link.size(), m.nsite);
  sized("site_pos", m.site_pos.size(), m.nsite);
  sized("site_R", m.site_R.size(), m.nsite);
  for (int s = 0; s < m.nsite; ++s) {
    if (m.site_link[s] < -1 || m.site_link[s] >= n) fail(at("site_link", s), fmt::format("{}, expected -1 to {}", m.site_link[s], n - 1));
    check_finite(at("site_pos", s), m.site_pos[s]);
    check_finite(at("site_R", s), m.site_R[s]);
  }
  if (m.nu < 0 || m.nu > kMaxActuators) fail("nu", fmt::format("{}, expected 0 to {}", m.nu, kMaxActuators));
  sized("actuator_link", m.actuator_link.size(), m.nu);
  sized("gear", m.gear.size(), m.nu);
  sized("ctrllimited", m.ctrllimited.size(), m.nu);
  sized("ctrl_lo", m.ctrl_lo.size(), m.nu);
  sized("ctrl_hi", m.ctrl_hi.size(), m.nu);
  for (int k = 0; k < m.nu; ++k) {
    if (m.actuator_link[k] < 0 || m.actuator_link[k] >= n)
      fail(at("actuator_link", k), fmt::format("{}, expected 0 to {}", m.actuator_link[k], n - 1));
    check_value(at("gear", k), std::abs(m.gear[k]), 0.0, kMaxGear);
    check_value(at("ctrl_lo", k), std::abs(m.ctrl_lo[k]), 0.0, kMaxCtrl);
    check_value(at("ctrl_hi", k), std::abs(m.ctrl_hi[k]), 0.0, kMaxCtrl);
    if (m.ctrllimited[k] && !(m.ctrl_lo[k] < m.ctrl_hi[k]))
      fail(at("ctrlrange", k), fmt::format("[{}, {}], expected lower < upper", m.ctrl_lo[k], m.ctrl_hi[k]));
  }
  check_value("timestep", m.timestep, kMinTimestep, kMaxTimestep);
  check_finite("gravity", m.gravity);
}

}  // namespace qmp::sim::articulated
