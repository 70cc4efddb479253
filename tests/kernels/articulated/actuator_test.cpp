// Actuator forces of the reference (kernels/articulated/reference.hpp): a motor is gear * ctrl,
// a position servo gear * kp * (ctrl - gear * q) (MuJoCo's <position> with a joint
// transmission: length = gear * q), clamped by ctrlrange and forcerange; and step_reference
// takes that force at the q the step starts from (explicit), with damping implicit.
#include <gtest/gtest.h>

#include <vector>

#include "kernels/articulated/reference.hpp"

namespace qmp::kernels {
namespace {

// One slide of mass m along the link z (horizontal: gravity along x), with damping d.
ArticulatedModel slide(double m, double d) {
  ArticulatedModel a;
  a.nlink = 1;
  a.parent = {-1};
  a.X_tree = {spatial::Transform{}};
  a.joint_type = {JointType::kSlide};
  a.qpos0 = {0.0};
  spatial::RigidInertia I;
  I.m = m;
  I.c.setZero();
  I.Ic = spatial::Mat3::Identity() * 0.01;
  a.inertia = {I};
  a.armature = {0.0};
  a.damping = {d};
  a.limited = {0};
  a.range_lo = a.range_hi = {0.0};
  a.link_name = {"body"};
  a.joint_name = {"slide"};
  a.gravity = spatial::Vec3(-9.81, 0, 0);
  a.timestep = 0.01;
  return a;
}

void add_actuator(ArticulatedModel& a, ActuatorType type, double gear, double kp, bool ctrllimited = false,
                  bool forcelimited = false, double flo = 0, double fhi = 0) {
  a.nu++;
  a.actuator_link.push_back(0);
  a.actuator_type.push_back(type);
  a.gear.push_back(gear);
  a.actuator_gain.push_back(type == ActuatorType::kPosition ? kp : 1.0);
  a.actuator_bias_q.push_back(type == ActuatorType::kPosition ? -kp : 0.0);
  a.ctrllimited.push_back(ctrllimited);
  a.ctrl_lo.push_back(-1.0);
  a.ctrl_hi.push_back(1.0);
  a.forcelimited.push_back(forcelimited);
  a.force_lo.push_back(flo);
  a.force_hi.push_back(fhi);
  a.actuator_name.push_back("a" + std::to_string(a.nu));
}

TEST(ActuatorForce, PositionServoIsGearKpTimesCtrlMinusGearQ) {
  ArticulatedModel a = slide(2.0, 0.0);
  add_actuator(a, ActuatorType::kPosition, 1.5, 40.0);
  std::vector<double> tau(1);
  for (double q : {-0.3, 0.0, 0.2})
    for (double u : {-2.0, 0.1, 0.7}) {
      actuator_force(a, std::vector<double>{q}, std::vector<double>{u}, tau);
      EXPECT_NEAR(tau[0], 40.0 * (u - 1.5 * q) * 1.5, 1e-12) << "q " << q << " ctrl " << u;
    }
}

TEST(ActuatorForce, MotorIgnoresQAndLimitsClamp) {
  ArticulatedModel a = slide(2.0, 0.0);
  add_actuator(a, ActuatorType::kMotor, 3.0, 0.0, /*ctrllimited=*/true);
  add_actuator(a, ActuatorType::kPosition, 2.0, 100.0, /*ctrllimited=*/true, /*forcelimited=*/true, -5.0, 8.0);
  std::vector<double> tau(1);
  // ctrl 4 -> 1 (both); servo 100 (1 - 2 * 0.5) = 0; motor 3 * 1.
  actuator_force(a, std::vector<double>{0.5}, std::vector<double>{4.0, 4.0}, tau);
  EXPECT_NEAR(tau[0], 3.0 + 0.0, 1e-12);
  // servo 100 (1 - 2 * -0.5) = 200 -> 8, joint force 2 * 8.
  actuator_force(a, std::vector<double>{-0.5}, std::vector<double>{0.5, 1.0}, tau);
  EXPECT_NEAR(tau[0], 1.5 + 16.0, 1e-12);
  // servo 100 (-1 - 2 * 0.5) = -200 -> -5.
  actuator_force(a, std::vector<double>{0.5}, std::vector<double>{0.0, -3.0}, tau);
  EXPECT_NEAR(tau[0], -10.0, 1e-12);
}

// One step by hand: (m + h d) qacc = kp (u - q0) - d v0 (the force at the starting q).
TEST(StepReference, PositionServoForceIsExplicit) {
  const double m = 2.0, d = 5.0, kp = 300.0;
  ArticulatedModel a = slide(m, d);
  add_actuator(a, ActuatorType::kPosition, 1.0, kp);
  RefData data(a);
  std::vector<double> q{0.1}, v{-0.4}, u{0.3}, qacc(1);
  const double h = a.timestep;
  const double want_acc = (kp * (0.3 - 0.1) - d * -0.4) / (m + h * d);
  step_reference(a, data, q, v, u, false, qacc);
  EXPECT_NEAR(qacc[0], want_acc, 1e-12);
  EXPECT_NEAR(v[0], -0.4 + h * want_acc, 1e-12);
  EXPECT_NEAR(q[0], 0.1 + h * v[0], 1e-12);
}

// A critically damped servo (kp = m / tau^2, d = 2 m / tau) settles on its target without
// overshooting more than the integrator's small error.
TEST(StepReference, CriticallyDampedServoSettles) {
  const double m = 1.0, tau = 0.02;
  ArticulatedModel a = slide(m, 2 * m / tau);
  a.timestep = 0.0025;
  add_actuator(a, ActuatorType::kPosition, 1.0, m / (tau * tau));
  RefData data(a);
  std::vector<double> q{0.0}, v{0.0}, u{0.1};
  double peak = 0;
  for (int k = 0; k < 200; ++k) {  // 0.5 s = 25 tau
    step_reference(a, data, q, v, u, false);
    peak = std::max(peak, q[0]);
  }
  EXPECT_NEAR(q[0], 0.1, 1e-6);
  EXPECT_LT(peak, 0.1 * 1.02);
}

}  // namespace
}  // namespace qmp::kernels
