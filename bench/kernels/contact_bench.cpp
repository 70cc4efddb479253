// The contact narrow phase (kernels/contact/narrow_phase.hpp), one pair type per benchmark, one
// thread: each iteration runs the pair on a pool of 64 blocks of kLanes random poses (geom 2's
// centre within 6 cm of geom 1's per axis), sizes as the Manipulation scene's. The kernels are
// branch-free, so the time does not depend on how many lanes touch; the counter `penetrating`
// says what share of the pool does.
//
//   BM_Contact/<pair>   items = contacts (one per lane); contacts/s is the same rate.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "kernels/contact/narrow_phase.hpp"

namespace {

using namespace qmp::kernels;
using namespace qmp::kernels::contact;

constexpr int kPool = 64;

// A random rotation per lane (normalised Gaussian quaternion), R row-major.
void random_pose(PoseLanes& p, std::mt19937& g, float reach, const PoseLanes* near) {
  std::normal_distribution<float> n;
  std::uniform_real_distribution<float> u(-1, 1);
  for (int i = 0; i < kLanes; ++i) {
    float w = n(g), x = n(g), y = n(g), z = n(g);
    const float s = 1.0f / std::sqrt(w * w + x * x + y * y + z * z);
    w *= s, x *= s, y *= s, z *= s;
    const float R[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
                        2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                        2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
    for (int k = 0; k < 9; ++k) p.R[k][i] = R[k];
    for (int k = 0; k < 3; ++k) p.p[k][i] = (near ? near->p[k][i] : 0.0f) + reach * u(g);
  }
}

void BM_Contact(benchmark::State& state, GeomType t1, GeomType t2) {
  // Sizes: a claw (box), a handle bar (capsule r 0.019, half-length 0.075), a fingertip sphere.
  auto size_of = [](GeomType t, float* s) {
    if (t == GeomType::kBox) s[0] = 0.045f, s[1] = 0.003f, s[2] = 0.015f;
    if (t == GeomType::kCapsule) s[0] = 0.019f, s[1] = 0.075f, s[2] = 0;
    if (t == GeomType::kSphere) s[0] = 0.02f, s[1] = s[2] = 0;
    if (t == GeomType::kPlane) s[0] = s[1] = s[2] = 0;
  };
  float s1[3], s2[3];
  size_of(t1, s1);
  size_of(t2, s2);
  std::mt19937 g(7);
  std::vector<PoseLanes> g1(kPool), g2(kPool);
  for (int b = 0; b < kPool; ++b) {
    random_pose(g1[b], g, 0.5f, nullptr);
    random_pose(g2[b], g, 0.06f, &g1[b]);
  }
  int penetrating = 0;
  for (int b = 0; b < kPool; ++b) {
    const ContactLanes c = collide(t1, s1, g1[b], t2, s2, g2[b]);
    for (int i = 0; i < kLanes; ++i) penetrating += c.dist[i] < 0;
  }
  Lanes acc{};
  for (auto _ : state) {
    for (int b = 0; b < kPool; ++b) {
      const ContactLanes c = collide(t1, s1, g1[b], t2, s2, g2[b]);
      acc += c.dist + c.pos[0] + c.normal[2];
    }
    benchmark::DoNotOptimize(acc);
  }
  const int64_t contacts = int64_t(state.iterations()) * kPool * kLanes;
  state.SetItemsProcessed(contacts);
  state.counters["penetrating"] = double(penetrating) / (kPool * kLanes);
  state.counters["contacts/s"] = benchmark::Counter(double(contacts), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_Contact, plane_box, GeomType::kPlane, GeomType::kBox);
BENCHMARK_CAPTURE(BM_Contact, capsule_box, GeomType::kCapsule, GeomType::kBox);
BENCHMARK_CAPTURE(BM_Contact, box_box, GeomType::kBox, GeomType::kBox);
BENCHMARK_CAPTURE(BM_Contact, plane_capsule, GeomType::kPlane, GeomType::kCapsule);
BENCHMARK_CAPTURE(BM_Contact, plane_sphere, GeomType::kPlane, GeomType::kSphere);
BENCHMARK_CAPTURE(BM_Contact, sphere_sphere, GeomType::kSphere, GeomType::kSphere);
BENCHMARK_CAPTURE(BM_Contact, sphere_capsule, GeomType::kSphere, GeomType::kCapsule);
BENCHMARK_CAPTURE(BM_Contact, capsule_capsule, GeomType::kCapsule, GeomType::kCapsule);
BENCHMARK_CAPTURE(BM_Contact, sphere_box, GeomType::kSphere, GeomType::kBox);

}  // namespace
