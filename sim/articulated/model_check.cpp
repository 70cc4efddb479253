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
  sized("actuator_type", m.actuator_type.size(), m.nu);
  sized("actuator_gain", m.actuator_gain.size(), m.nu);
  sized("actuator_bias_q", m.actuator_bias_q.size(), m.nu);
  sized("forcelimited", m.forcelimited.size(), m.nu);
  sized("force_lo", m.force_lo.size(), m.nu);
  sized("force_hi", m.force_hi.size(), m.nu);
  for (int k = 0; k < m.nu; ++k) {
    check_value(at("actuator_gain", k), std::abs(m.actuator_gain[k]), 0.0, kMaxGain);
    check_value(at("actuator_bias_q", k), std::abs(m.actuator_bias_q[k]), 0.0, kMaxGain);
    check_value(at("force_lo", k), std::abs(m.force_lo[k]), 0.0, kMaxForce);
    check_value(at("force_hi", k), std::abs(m.force_hi[k]), 0.0, kMaxForce);
    if (m.forcelimited[k] && !(m.force_lo[k] < m.force_hi[k]))
      fail(at("forcerange", k), fmt::format("[{}, {}], expected lower < upper", m.force_lo[k], m.force_hi[k]));
    if (m.actuator_link[k] < 0 || m.actuator_link[k] >= n)
      fail(at("actuator_link", k), fmt::format("{}, expected 0 to {}", m.actuator_link[k], n - 1));
    check_value(at("gear", k), std::abs(m.gear[k]), 0.0, kMaxGear);
    check_value(at("ctrl_lo", k), std::abs(m.ctrl_lo[k]), 0.0, kMaxCtrl);
    check_value(at("ctrl_hi", k), std::abs(m.ctrl_hi[k]), 0.0, kMaxCtrl);
    if (m.ctrllimited[k] && !(m.ctrl_lo[k] < m.ctrl_hi[k]))
      fail(at("ctrlrange", k), fmt::format("[{}, {}], expected lower < upper", m.ctrl_lo[k], m.ctrl_hi[k]));
  }
  // Geoms, placements and contact pairs: only sizes, indices and finiteness (the loader checks
  // each value against its line).
  if (m.ngeom < 0 || m.ngeom > kMaxGeoms) fail("ngeom", fmt::format("{}, expected 0 to {}", m.ngeom, kMaxGeoms));
  sized("geom_type", m.geom_type.size(), m.ngeom);
  sized("geom_link", m.geom_link.size(), m.ngeom);
  sized("geom_pos", m.geom_pos.size(), m.ngeom);
  sized("geom_R", m.geom_R.size(), m.ngeom);
  sized("geom_size", m.geom_size.size(), m.ngeom);
  sized("geom_friction", m.geom_friction.size(), m.ngeom);
  sized("geom_margin", m.geom_margin.size(), m.ngeom);
  sized("geom_contype", m.geom_contype.size(), m.ngeom);
  sized("geom_conaffinity", m.geom_conaffinity.size(), m.ngeom);
  sized("geom_name", m.geom_name.size(), m.ngeom);
  sized("geom_top", m.geom_top.size(), m.ngeom);
  for (int g = 0; g < m.ngeom; ++g) {
    if (m.geom_link[g] < -1 || m.geom_link[g] >= n) fail(at("geom_link", g), fmt::format("{}, expected -1 to {}", m.geom_link[g], n - 1));
    if (m.geom_top[g] < -1 || m.geom_top[g] >= m.ntop)
      fail(at("geom_top", g), fmt::format("{}, expected -1 to {}", m.geom_top[g], m.ntop - 1));
    check_finite(at("geom_pos", g), m.geom_pos[g]);
    check_finite(at("geom_R", g), m.geom_R[g]);
    check_finite(at("geom_size", g), m.geom_size[g]);
    check_value(at("geom_friction", g), m.geom_friction[g], 0.0, kMaxFriction);
    check_value(at("geom_margin", g), m.geom_margin[g], 0.0, kMaxLength);
  }
  sized("top_name", m.top_name.size(), m.ntop);
  sized("top_pos", m.top_pos.size(), m.ntop);
  sized("link_top", m.link_top.size(), n);
  sized("site_top", m.site_top.size(), m.nsite);
  for (int t = 0; t < m.ntop; ++t) check_finite(at("top_pos", t), m.top_pos[t]);
  for (int i = 0; i < n; ++i)
    if (m.link_top[i] < 0 || m.link_top[i] >= m.ntop) fail(at("link_top", i), fmt::format("{}, expected 0 to {}", m.link_top[i], m.ntop - 1));
  for (int s = 0; s < m.nsite; ++s)
    if (m.site_top[s] < -1 || m.site_top[s] >= m.ntop)
      fail(at("site_top", s), fmt::format("{}, expected -1 to {}", m.site_top[s], m.ntop - 1));
  sized("pair_geom1", m.pair_geom1.size(), m.npair);
  sized("pair_geom2", m.pair_geom2.size(), m.npair);
  sized("pair_friction", m.pair_friction.size(), m.npair);
  sized("pair_margin", m.pair_margin.size(), m.npair);
  sized("pair_condim", m.pair_condim.size(), m.npair);
  for (int p = 0; p < m.npair; ++p) {
    if (m.pair_geom1[p] < 0 || m.pair_geom1[p] >= m.ngeom || m.pair_geom2[p] < 0 || m.pair_geom2[p] >= m.ngeom ||
        m.pair_geom1[p] == m.pair_geom2[p])
      fail(at("pair", p), fmt::format("geoms {} and {}, expected two different geoms 0 to {}", m.pair_geom1[p], m.pair_geom2[p],
                                      m.ngeom - 1));
    // The contact engine's narrow phase (kernels/contact) collides planes, spheres, capsules and
    // boxes; the MJCF loader refuses the rest with their line, this catches models built by hand.
    for (int g : {m.pair_geom1[p], m.pair_geom2[p]})
      if (m.geom_type[g] == kernels::GeomType::kCylinder)
        fail(at("pair", p), fmt::format("geom '{}' is a cylinder; the contact engine collides planes, spheres, "
                                        "capsules and boxes (use a capsule)",
                                        m.geom_name[g]));
    if (m.geom_type[m.pair_geom1[p]] == kernels::GeomType::kPlane && m.geom_type[m.pair_geom2[p]] == kernels::GeomType::kPlane)
      fail(at("pair", p), fmt::format("two planes ('{}', '{}') cannot collide", m.geom_name[m.pair_geom1[p]],
                                      m.geom_name[m.pair_geom2[p]]));
    check_value(at("pair_friction", p), m.pair_friction[p], 0.0, kMaxFriction);
    check_value(at("pair_margin", p), m.pair_margin[p], 0.0, kMaxLength);
  }
  check_value("timestep", m.timestep, kMinTimestep, kMaxTimestep);
  check_finite("gravity", m.gravity);
}

}  // namespace qmp::sim::articulated
