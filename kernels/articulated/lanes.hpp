// The batched float kernels: one SIMD lane per instance, kLanes instances per call.
//
// Each kernel processes one block of kLanes instances whose per-instance arrays are laid out
// "dof-major": element (j, lane) of an (n x stride) array is at p[j * stride + lane], with the
// block's lane 0 at p. A vector of kLanes floats is a GCC vector type; on an AVX-512 machine it
// is one zmm register, elsewhere the compiler splits it (that is the fallback: the same code,
// narrower instructions). Callers pad the instance count to a multiple of kLanes and fill the
// padding lanes with a valid state, so there is no separate scalar tail.
//
// The model's structure (parent, joint type, constant transforms) is the same for every lane,
// so the branches on it are uniform; joint axes are +z of their link frames (see model.hpp), so
// S is a unit vector and every product with S is a component pick.
#pragma once

#include <cstddef>
#include <cstring>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#include <vector>

#include "kernels/articulated/model.hpp"

namespace qmp::kernels {

inline constexpr int kLanes = 16;
typedef float Lanes __attribute__((vector_size(kLanes * sizeof(float))));
typedef int LanesI __attribute__((vector_size(kLanes * sizeof(int))));

inline Lanes lanes_load(const float* p) {
  Lanes v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void lanes_store(float* p, Lanes v) { std::memcpy(p, &v, sizeof v); }
inline Lanes lanes_splat(float s) { return Lanes{} + s; }

// Lane l = p[index[l]]: one vgatherdps where the build has AVX-512 (both CPU families qmp runs
// on), a loop elsewhere. The contact stages gather the lanes of instances spread over a unit of
// blocks (sim/articulated/contact.hpp).
inline Lanes lanes_gather(const float* p, LanesI index) {
#if defined(__AVX512F__)
  return (Lanes)_mm512_i32gather_ps((__m512i)index, p, 4);
#else
  Lanes v;
  for (int l = 0; l < kLanes; ++l) v[l] = p[index[l]];
  return v;
#endif
}
// p[index[l]] = v[l] in the lanes where mask is set (indices distinct).
inline void lanes_scatter(float* p, LanesI index, LanesI mask, Lanes v) {
#if defined(__AVX512F__)
  const __mmask16 m = _mm512_test_epi32_mask((__m512i)mask, (__m512i)mask);
  _mm512_mask_i32scatter_ps(p, m, (__m512i)index, (__m512)v, 4);
#else
  for (int l = 0; l < kLanes; ++l)
    if (mask[l]) p[index[l]] = v[l];
#endif
}

// Writes base + l for every lane l whose mask is set (nonzero), in lane order, to out, and returns
// how many. out must have room for kLanes ints: all of them are written (the register form of
// vpcompressd, then one store; the memory form is microcoded on Zen 4).
inline int lanes_compress_indices(LanesI mask, int base, int* out) {
#if defined(__AVX512F__)
  const __mmask16 m = _mm512_test_epi32_mask((__m512i)mask, (__m512i)mask);
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i packed = _mm512_maskz_compress_epi32(m, _mm512_add_epi32(lane, _mm512_set1_epi32(base)));
  _mm512_storeu_si512(out, packed);
  return __builtin_popcount(m);
#else
  int n = 0;
  for (int l = 0; l < kLanes; ++l)
    if (mask[l]) out[n++] = base + l;
  for (int k = n; k < kLanes; ++k) out[k] = 0;
  return n;
#endif
}

// sin and cos of every lane (Cody-Waite reduction by pi/2, Cephes' single-precision
// polynomials on [-pi/4, pi/4]); max error about 2e-7 for |x| < 6e3, branch-free.
void lanes_sincos(Lanes x, Lanes& s, Lanes& c);

// Float constants of an ArticulatedModel, as the lane kernels read them.
struct LanesModel {
  explicit LanesModel(const ArticulatedModel& model);
  int nlink = 0;
  std::vector<int> parent;            // (nlink)
  std::vector<unsigned char> hinge;   // (nlink) 1 hinge, 0 slide
  std::vector<float> E_tree;          // (nlink x 9) R_LP row-major
  std::vector<float> r_tree;          // (nlink x 3) p_PL in P
  std::vector<float> qpos0;           // (nlink)
  std::vector<float> mass;            // (nlink)
  std::vector<float> com;             // (nlink x 3) centre of mass in L
  std::vector<float> I_o;             // (nlink x 9) rotational inertia about L's origin
  std::vector<float> armature;        // (nlink)
  float gravity[3] = {0, 0, 0};
};

// Upper bound on links for the kernels' stack scratch.
inline constexpr int kMaxLanesLinks = 32;

// Forward dynamics by ABA for one block of kLanes instances.
//   q, qvel, tau: (nv x stride) inputs; qacc: (nv x stride) output;
//   extra_diag: (nv) added to M's diagonal for every lane (h * damping: implicit damping), may be null;
//   kinetic: (kLanes) output, kinetic energy of the input state (armature excluded), may be null.
void aba_lanes(const LanesModel& m, const float* q, const float* qvel, const float* tau, float* qacc, size_t stride,
               const float* extra_diag, float* kinetic);

// The bias forces for one block (RNEA with qacc = 0, RBDA table 5.1): bias = C(q, qvel) qvel + g(q),
// so that M qacc = tau - bias. q, qvel: (nv x stride) inputs; bias: (nv x stride) output;
// kinetic: as aba_lanes (may be null). With a constant A = M + h diag(damping) (every tree of
// one joint or of slides only), qacc = A^-1 (tau - bias) is ABA's result at a fraction of its cost.
// Twin: reference rnea with qacc = 0.
void bias_lanes(const LanesModel& m, const float* q, const float* qvel, float* bias, size_t stride, float* kinetic);

// World frames of every link for one block, from the joint values q (nv x stride):
// R_LW[i] (row-major; its rows are link i's axes in world coordinates) and p_WL[i] (link i's
// origin in world). root_offset (may be null) translates whole trees per instance: a root link i
// (parent -1) with root_group[i] >= 0 is shifted by lanes (3 * root_group[i] + k) * stride of
// root_offset, and its descendants with it.
struct LinkFramesLanes {
  Lanes R_LW[kMaxLanesLinks][9];
  Lanes p_WL[kMaxLanesLinks][3];
};
void link_frames_lanes(const LanesModel& m, const float* q, size_t stride, const float* root_offset,
                       const int* root_group, LinkFramesLanes& out);

// World positions of the given sites for one block: site_xpos is (nsite x 3 x stride):
// element (s, k, lane) at site_xpos[(3 * s + k) * stride + lane].
// top_offset (ntop x 3 x stride, may be null) places the model's top-level bodies per instance
// (ArticulatedModel::link_top, site_top), as in link_frames_lanes.
void site_positions_lanes(const LanesModel& m, const ArticulatedModel& model, const float* q, size_t stride,
                          float* site_xpos, const float* top_offset = nullptr);

}  // namespace qmp::kernels
