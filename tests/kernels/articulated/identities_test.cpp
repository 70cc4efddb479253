// Identities between the scalar reference algorithms, on random trees built in code (this layer
// knows no MJCF), and the SIMD lanes kernel against the scalar reference per instance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <vector>

#include "kernels/articulated/lanes.hpp"
#include "kernels/articulated/reference.hpp"

namespace qmp::kernels {
namespace {

using spatial::Mat3;
using spatial::Vec3;

Mat3 random_rotation(std::mt19937& g) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(g), n(g), n(g), n(g));
  return q.normalized().toRotationMatrix();
}

// A random tree of n links: parent[i] uniform in [-1, i), random frames, mixed hinges and
// slides, random positive-definite inertias, damping, armature, qpos0, one site per leaf.
ArticulatedModel random_tree(int n, unsigned seed, bool chain = false) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1, 1), pos(0.05, 1.0);
  ArticulatedModel m;
  m.nlink = n;
  for (int i = 0; i < n; ++i) {
    m.parent.push_back(chain ? i - 1 : (i == 0 ? -1 : static_cast<int>(g() % (i + 1)) - 1));
    spatial::Transform X;
    X.E = random_rotation(g);
    X.r = Vec3(u(g), u(g), u(g)) * 0.3;
    m.X_tree.push_back(X);
    m.joint_type.push_back(g() % 4 == 0 ? JointType::kSlide : JointType::kHinge);
    m.qpos0.push_back(0.2 * u(g));
    spatial::RigidInertia I;
    I.m = pos(g);
    I.c = Vec3(u(g), u(g), u(g)) * 0.2;
    const Mat3 R = random_rotation(g);
    I.Ic = R * Vec3(pos(g), pos(g), pos(g)).asDiagonal() * R.transpose() * 0.05;
    m.inertia.push_back(I);
    m.armature.push_back(0.01 * pos(g));
    m.damping.push_back(0.3 * pos(g));
    m.limited.push_back(0);
    m.range_lo.push_back(0);
    m.range_hi.push_back(0);
    m.link_name.push_back("l" + std::to_string(i));
    m.joint_name.push_back("j" + std::to_string(i));
    m.nu++;
    m.actuator_link.push_back(i);
    m.gear.push_back(1.0 + i);
    m.actuator_type.push_back(ActuatorType::kMotor);
    m.actuator_gain.push_back(1.0);
    m.actuator_bias_q.push_back(0.0);
    m.ctrllimited.push_back(0);
    m.ctrl_lo.push_back(0);
    m.ctrl_hi.push_back(0);
    m.forcelimited.push_back(0);
    m.force_lo.push_back(0);
    m.force_hi.push_back(0);
    m.actuator_name.push_back("m" + std::to_string(i));
  }
  for (int i = 0; i < n; ++i) {
    m.site_link.push_back(i);
    m.site_pos.push_back(Vec3(u(g), u(g), u(g)) * 0.2);
    m.site_R.push_back(Mat3::Identity());
    m.site_name.push_back("s" + std::to_string(i));
  }
  m.nsite = n;
  m.timestep = 0.002;
  return m;
}

std::vector<double> random_vec(std::mt19937& g, int n, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  std::vector<double> v(n);
  for (auto& x : v) x = u(g);
  return v;
}

class Identities : public ::testing::TestWithParam<int> {};

TEST_P(Identities, AbaInvertsRnea) {
  const ArticulatedModel m = random_tree(3 + GetParam() * 3, 100 + GetParam());
  RefData d(m);
  std::mt19937 g(1);
  double worst = 0;
  for (int t = 0; t < 20; ++t) {
    const auto q = random_vec(g, m.nq(), 3.0), v = random_vec(g, m.nv(), 2.0), a = random_vec(g, m.nv(), 5.0);
    std::vector<double> tau(m.nv()), a2(m.nv());
    rnea(m, d, q, v, a, tau);
    aba(m, d, q, v, tau, a2);
    for (int i = 0; i < m.nv(); ++i) worst = std::max(worst, std::abs(a2[i] - a[i]) / (1 + std::abs(a[i])));
  }
  EXPECT_LE(worst, 1e-10);
}

TEST_P(Identities, CrbaTimesAbaIsTauMinusBias) {
  const ArticulatedModel m = random_tree(3 + GetParam() * 3, 200 + GetParam());
  RefData d(m);
  std::mt19937 g(2);
  for (int t = 0; t < 20; ++t) {
    const auto q = random_vec(g, m.nq(), 3.0), v = random_vec(g, m.nv(), 2.0), tau = random_vec(g, m.nv(), 5.0);
    std::vector<double> qacc(m.nv()), bias(m.nv()), zero(m.nv(), 0.0);
    aba(m, d, q, v, tau, qacc);
    rnea(m, d, q, v, zero, bias);
    Eigen::MatrixXd M;
    crba(m, d, q, M);
    EXPECT_LE((M - M.transpose()).norm(), 1e-12);
    EXPECT_GT(M.llt().info() == Eigen::Success, 0) << "M must be positive definite";
    const Eigen::VectorXd lhs = M * Eigen::Map<const Eigen::VectorXd>(qacc.data(), m.nv());
    for (int i = 0; i < m.nv(); ++i) EXPECT_NEAR(lhs[i], tau[i] - bias[i], 1e-10 * (1 + std::abs(tau[i])));
  }
}

TEST_P(Identities, ImplicitDampingSolvesShiftedSystem) {
  const ArticulatedModel m = random_tree(3 + GetParam() * 3, 300 + GetParam());
  RefData d(m);
  std::mt19937 g(3);
  const auto q = random_vec(g, m.nq(), 3.0), v = random_vec(g, m.nv(), 2.0), tau = random_vec(g, m.nv(), 5.0);
  const auto extra = random_vec(g, m.nv(), 1.0);
  std::vector<double> e(m.nv()), qacc(m.nv()), bias(m.nv()), zero(m.nv(), 0.0);
  for (int i = 0; i < m.nv(); ++i) e[i] = std::abs(extra[i]);
  aba(m, d, q, v, tau, qacc, e);
  rnea(m, d, q, v, zero, bias);
  Eigen::MatrixXd M;
  crba(m, d, q, M);
  M.diagonal() += Eigen::Map<const Eigen::VectorXd>(e.data(), m.nv());
  const Eigen::VectorXd lhs = M * Eigen::Map<const Eigen::VectorXd>(qacc.data(), m.nv());
  for (int i = 0; i < m.nv(); ++i) EXPECT_NEAR(lhs[i], tau[i] - bias[i], 1e-10 * (1 + std::abs(tau[i])));
}

TEST_P(Identities, SiteJacobianMatchesFiniteDifferences) {
  const ArticulatedModel m = random_tree(3 + GetParam() * 3, 400 + GetParam());
  RefData d(m);
  std::mt19937 g(4);
  const auto q = random_vec(g, m.nq(), 3.0);
  for (int s = 0; s < m.nsite; ++s) {
    Eigen::Matrix<double, 6, Eigen::Dynamic> J;
    site_jacobian(m, d, q, s, J);
    for (int j = 0; j < m.nv(); ++j) {
      auto qp = q, qm = q;
      const double eps = 1e-6;
      qp[j] += eps;
      qm[j] -= eps;
      forward_kinematics(m, d, qp);
      const Vec3 pp = site_position(m, d, s);
      const Mat3 Rp = site_rotation(m, d, s);
      forward_kinematics(m, d, qm);
      const Vec3 pm = site_position(m, d, s);
      const Mat3 Rm = site_rotation(m, d, s);
      const Vec3 dp = (pp - pm) / (2 * eps);
      const Mat3 W = (Rp - Rm) / (2 * eps) * Rp.transpose();  // skew(omega) to first order
      const Vec3 w(W(2, 1), W(0, 2), W(1, 0));
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(J(3 + k, j), dp[k], 1e-6) << "site " << s << " dof " << j;
        EXPECT_NEAR(J(k, j), w[k], 1e-5) << "site " << s << " dof " << j;
      }
    }
  }
}

// Semi-implicit Euler is symplectic: without damping or actuation the energy error oscillates
// with an amplitude of order h and does not grow. Checked two ways over 2 s of motion:
//   bound: |E(t) - E(0)| <= 0.005 J * (1 + E_scale), E_scale = max kinetic energy seen, at h = 1 ms;
//   order: at h = 0.25 ms the worst error is at most 0.35x that at h = 1 ms (first order: 0.25x).
double worst_energy_error(ArticulatedModel m, double h, double* ke_scale) {
  m.timestep = h;
  RefData d(m);
  std::mt19937 g(5);
  auto q = random_vec(g, m.nq(), 1.0), v = random_vec(g, m.nv(), 1.0);
  const std::vector<double> ctrl(m.nu, 0.0);
  const double E0 = kinetic_energy(m, d, q, v) + potential_energy(m, d, q);
  double worst = 0;
  *ke_scale = 0;
  for (int step = 0; step < static_cast<int>(2.0 / h); ++step) {
    step_reference(m, d, q, v, ctrl, false);
    const double ke = kinetic_energy(m, d, q, v);
    *ke_scale = std::max(*ke_scale, ke);
    worst = std::max(worst, std::abs(ke + potential_energy(m, d, q) - E0));
  }
  return worst;
}

TEST_P(Identities, EnergyDriftBounded) {
  ArticulatedModel m = random_tree(3 + GetParam() * 2, 500 + GetParam(), /*chain=*/true);
  for (auto& x : m.damping) x = 0.0;
  double scale = 0, scale_fine = 0;
  const double err = worst_energy_error(m, 1e-3, &scale);
  const double err_fine = worst_energy_error(m, 2.5e-4, &scale_fine);
  std::printf("energy, %d links: max |dE| %.3g J at h=1ms, %.3g J at h=0.25ms (max kinetic %.3g J)\n", m.nlink, err,
              err_fine, scale);
  EXPECT_LE(err, 0.005 * (1.0 + scale));
  EXPECT_LE(err_fine, 0.35 * err);
}

// The SIMD kernel equals the scalar reference per instance: every lane its own random state.
// Tolerance: float32 against double, |a_simd - a_ref| <= 2e-4 (1 + |a_ref|).
TEST_P(Identities, LanesAbaEqualsReferencePerInstance) {
  const ArticulatedModel m = random_tree(3 + GetParam() * 3, 600 + GetParam());
  const LanesModel lm(m);
  RefData d(m);
  std::mt19937 g(6);
  constexpr int kBlocks = 3;
  const size_t stride = kBlocks * kLanes;
  std::vector<float> q(m.nq() * stride), v(m.nv() * stride), tau(m.nv() * stride), qacc(m.nv() * stride);
  std::vector<float> ke(stride), extra(m.nv());
  std::vector<std::vector<double>> Q, V, T;
  for (size_t i = 0; i < stride; ++i) {
    Q.push_back(random_vec(g, m.nq(), 3.0));
    V.push_back(random_vec(g, m.nv(), 2.0));
    T.push_back(random_vec(g, m.nv(), 5.0));
    for (int j = 0; j < m.nv(); ++j) {
      // Round the inputs to float first so both sides solve the same problem.
      Q[i][j] = q[j * stride + i] = static_cast<float>(Q[i][j]);
      V[i][j] = v[j * stride + i] = static_cast<float>(V[i][j]);
      T[i][j] = tau[j * stride + i] = static_cast<float>(T[i][j]);
    }
  }
  std::vector<double> ed(m.nv());
  for (int j = 0; j < m.nv(); ++j) ed[j] = extra[j] = static_cast<float>(m.timestep * m.damping[j]);
  for (int b = 0; b < kBlocks; ++b)
    aba_lanes(lm, q.data() + b * kLanes, v.data() + b * kLanes, tau.data() + b * kLanes, qacc.data() + b * kLanes, stride,
              extra.data(), ke.data() + b * kLanes);
  double worst = 0, worst_ke = 0;
  for (size_t i = 0; i < stride; ++i) {
    std::vector<double> a(m.nv());
    aba(m, d, Q[i], V[i], T[i], a, ed);
    for (int j = 0; j < m.nv(); ++j) {
      const double err = std::abs(qacc[j * stride + i] - a[j]) / (1 + std::abs(a[j]));
      worst = std::max(worst, err);
      ASSERT_LE(err, 2e-4) << "lane " << i << " dof " << j;
    }
    // The kernel's energy excludes armature; add it back to compare with 1/2 v^T M v.
    double ke_ref = kinetic_energy(m, d, Q[i], V[i]);
    for (int j = 0; j < m.nv(); ++j) ke_ref -= 0.5 * m.armature[j] * V[i][j] * V[i][j];
    worst_ke = std::max(worst_ke, std::abs(ke[i] - ke_ref) / (1 + ke_ref));
    ASSERT_LE(std::abs(ke[i] - ke_ref), 1e-4 * (1 + ke_ref)) << "lane " << i;
  }
  std::printf("lanes vs reference, %d links: max rel qacc err %.3g, kinetic %.3g\n", m.nlink, worst, worst_ke);
}

// bias_lanes against its twin, reference rnea with qacc = 0, every lane its own random state.
// Tolerance: float32 against double, |b_simd - b_ref| <= 2e-4 (1 + |b_ref|).
TEST_P(Identities, LanesBiasEqualsRneaPerInstance) {
  const ArticulatedModel m = random_tree(3 + GetParam() * 3, 700 + GetParam());
  const LanesModel lm(m);
  RefData d(m);
  std::mt19937 g(8);
  constexpr int kBlocks = 3;
  const size_t stride = kBlocks * kLanes;
  std::vector<float> q(m.nq() * stride), v(m.nv() * stride), bias(m.nv() * stride), ke(stride), ke_aba(stride);
  std::vector<float> tau(m.nv() * stride, 0.0f), qacc(m.nv() * stride);
  std::vector<std::vector<double>> Q, V;
  for (size_t i = 0; i < stride; ++i) {
    Q.push_back(random_vec(g, m.nq(), 3.0));
    V.push_back(random_vec(g, m.nv(), 2.0));
    for (int j = 0; j < m.nv(); ++j) {
      Q[i][j] = q[j * stride + i] = static_cast<float>(Q[i][j]);
      V[i][j] = v[j * stride + i] = static_cast<float>(V[i][j]);
    }
  }
  for (int b = 0; b < kBlocks; ++b) {
    bias_lanes(lm, q.data() + b * kLanes, v.data() + b * kLanes, bias.data() + b * kLanes, stride, ke.data() + b * kLanes);
    aba_lanes(lm, q.data() + b * kLanes, v.data() + b * kLanes, tau.data() + b * kLanes, qacc.data() + b * kLanes, stride,
              nullptr, ke_aba.data() + b * kLanes);
  }
  double worst = 0;
  const std::vector<double> zero(m.nv(), 0.0);
  for (size_t i = 0; i < stride; ++i) {
    std::vector<double> b_ref(m.nv());
    rnea(m, d, Q[i], V[i], zero, b_ref);
    for (int j = 0; j < m.nv(); ++j) {
      const double err = std::abs(bias[j * stride + i] - b_ref[j]) / (1 + std::abs(b_ref[j]));
      worst = std::max(worst, err);
      ASSERT_LE(err, 2e-4) << "lane " << i << " dof " << j;
    }
    ASSERT_NEAR(ke[i], ke_aba[i], 1e-6 * (1 + ke_aba[i])) << "lane " << i;  // the same first pass
  }
  std::printf("bias lanes vs rnea, %d links: max rel err %.3g\n", m.nlink, worst);
}

TEST(Lanes, SinCosAccurate) {
  float xs[kLanes];
  double worst = 0;
  for (int t = 0; t < 2000; ++t) {
    for (int l = 0; l < kLanes; ++l) xs[l] = -100.0f + 200.0f * ((t * kLanes + l) % 32749) / 32749.0f;
    Lanes s, c;
    lanes_sincos(lanes_load(xs), s, c);
    for (int l = 0; l < kLanes; ++l)
      worst = std::max({worst, std::abs(s[l] - std::sin(double(xs[l]))), std::abs(c[l] - std::cos(double(xs[l])))});
  }
  EXPECT_LE(worst, 5e-7);
}

// lanes_gather / lanes_scatter (vgatherdps / vscatterdps where the build has AVX-512) against
// the plain loop, on random offsets into a table, and a mask that skips lanes.
TEST(LanesGather, MatchesThePlainLoop) {
#if defined(__AVX512F__)
  std::printf("[ lanes ] gather/scatter: the AVX-512 instructions\n");
#else
  std::printf("[ lanes ] gather/scatter: the plain loop (no AVX-512 in this build)\n");
#endif
  std::mt19937 g(3);
  std::vector<float> table(4096);
  for (float& x : table) x = std::uniform_real_distribution<float>(-1, 1)(g);
  for (int t = 0; t < 200; ++t) {
    LanesI at, mask;
    std::vector<int> perm(table.size());
    for (size_t k = 0; k < perm.size(); ++k) perm[k] = int(k);
    std::shuffle(perm.begin(), perm.end(), g);  // distinct offsets, as scatter needs
    for (int l = 0; l < kLanes; ++l) at[l] = perm[l], mask[l] = (g() & 1) ? -1 : 0;
    const Lanes v = lanes_gather(table.data(), at);
    for (int l = 0; l < kLanes; ++l) EXPECT_EQ(v[l], table[at[l]]);
    std::vector<float> out = table;
    const Lanes w = v * 2.0f + 1.0f;
    lanes_scatter(out.data(), at, mask, w);
    std::vector<float> want = table;
    for (int l = 0; l < kLanes; ++l)
      if (mask[l]) want[at[l]] = w[l];
    EXPECT_EQ(out, want);
  }
}

// lanes_compress_indices (vpcompressd where the build has AVX-512) against the plain loop, on
// random masks including none and all lanes.
TEST(LanesCompress, MatchesThePlainLoop) {
  std::mt19937 g(5);
  for (int t = 0; t < 300; ++t) {
    LanesI mask;
    for (int l = 0; l < kLanes; ++l) mask[l] = t == 0 ? 0 : t == 1 ? -1 : (g() % 3 == 0 ? int(g() | 1) : 0);
    const int base = int(g() % 1000) - 500;
    std::vector<int> want;
    for (int l = 0; l < kLanes; ++l)
      if (mask[l]) want.push_back(base + l);
    int out[kLanes];
    const int n = lanes_compress_indices(mask, base, out);
    ASSERT_EQ(n, int(want.size()));
    EXPECT_EQ(std::vector<int>(out, out + n), want);
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, Identities, ::testing::Range(0, 4));

}  // namespace
}  // namespace qmp::kernels
