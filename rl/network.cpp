#include "rl/network.hpp"

#include <algorithm>
#include <stdexcept>
#include <type_traits>

#include "kernels/dense.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/linear.hpp"

namespace qmp::rl {

using kernels::cmap;
using kernels::map;

NetVariant parse_net_variant(const std::string& s) {
  if (s == "separate") return NetVariant::kSeparate;
  if (s == "shared") return NetVariant::kShared;
  if (s == "multihead") return NetVariant::kMultihead;
  throw std::invalid_argument("network variant '" + s + "': expected one of separate, shared, multihead");
}

const char* net_variant_name(NetVariant v) {
  switch (v) {
    case NetVariant::kSeparate: return "separate";
    case NetVariant::kShared: return "shared";
    case NetVariant::kMultihead: return "multihead";
  }
  return "?";
}

HeadedNet add_headed_net(kernels::ParamLayout& layout, int in, const std::vector<int>& hidden, int out,
                         kernels::Activation act, int n_heads, const std::string& prefix) {
  if (hidden.empty()) throw std::invalid_argument("network '" + prefix + "': hidden must list at least one width");
  if (n_heads < 1) throw std::invalid_argument("network '" + prefix + "': n_heads must be >= 1");
  HeadedNet net;
  kernels::MlpShape trunk{{in}, act};
  trunk.widths.insert(trunk.widths.end(), hidden.begin(), hidden.end());
  net.trunk = kernels::add_mlp(layout, trunk, prefix + "trunk.");
  for (int h = 0; h < n_heads; ++h)
    net.heads.push_back(kernels::add_mlp(layout, kernels::MlpShape{{hidden.back(), out}, act},
                                         prefix + "head" + std::to_string(h) + "."));
  return net;
}

void init_headed_net(const HeadedNet& net, float* params, uint64_t seed, uint64_t stream) {
  kernels::mlp_init_uniform(net.trunk, params, seed, stream);
  // Heads draw from the same stream id under a different key, so no two tensors share draws.
  for (int h = 0; h < net.n_heads(); ++h)
    kernels::mlp_init_uniform(net.heads[h], params, seed + 0x9E3779B97F4A7C15ull * uint64_t(h + 1), stream);
}

template <class T>
HeadedWorkspace<T>::HeadedWorkspace(const HeadedNet& net, ptrdiff_t max_cols)
    : trunk(net.trunk.shape, max_cols), ld_y(kernels::padded_ld(net.out())), ld_h(kernels::padded_ld(net.hidden())) {
  y.assign(static_cast<size_t>(ld_y * max_cols), T(0));
  dh.assign(static_cast<size_t>(ld_h * max_cols), T(0));
  int max_w = 0;
  for (int l = 0; l < net.trunk.shape.n_layers(); ++l) max_w = std::max(max_w, net.trunk.shape.widths[l + 1]);
  ld_t = kernels::padded_ld(max_w);
  for (auto& d : dt) d.assign(static_cast<size_t>(ld_t * max_cols), T(0));
}

template <class T>
void headed_forward(const HeadedNet& net, const T* params, HeadedWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                    std::span<const ptrdiff_t> seg) {
  const ptrdiff_t N = seg.back();
  // The trunk's output is a hidden layer: activated too.
  kernels::mlp_forward(net.trunk, params, ws.trunk, X, ld_x, N, net.activation());
  for (int h = 0; h < net.n_heads(); ++h) {
    const kernels::Mlp& head = net.heads[h];
    const ptrdiff_t n = seg[h + 1] - seg[h];
    if (n == 0) continue;
    kernels::linear_forward(ws.y.data() + seg[h] * ws.ld_y, ws.ld_y, params + head.W[0].offset, head.W[0].ld,
                            params + head.b[0].offset, ws.h() + seg[h] * ws.h_ld(), ws.h_ld(), net.out(),
                            net.hidden(), n, ws.gemm_threads);
  }
}

namespace {
// C (m x N) = W[:, c0 : c0 + m]^T D;  W (out x in) ld_w, D (out x N) ld_d.
template <class T>
void gemm_wt(T* C, ptrdiff_t ldc, const T* W, ptrdiff_t ld_w, ptrdiff_t out, ptrdiff_t c0, ptrdiff_t m, const T* D,
             ptrdiff_t ld_d, ptrdiff_t N, int threads) {
  if constexpr (std::is_same_v<T, float>)
    kernels::gemm(m, N, out, W + c0 * ld_w, ld_w, 1, D, 1, ld_d, 0.0f, C, ldc, threads);
  else
    map(C, m, N, ldc).noalias() = cmap(W + c0 * ld_w, out, m, ld_w).transpose() * cmap(D, out, N, ld_d);
}
}  // namespace

template <class T>
void headed_backward(const HeadedNet& net, const T* params, T* grads, HeadedWorkspace<T>& ws, const T* X,
                     ptrdiff_t ld_x, const T* dY, ptrdiff_t ld_dy, std::span<const ptrdiff_t> seg, T* dX,
                     ptrdiff_t ld_dx, T beta, bool param_grads) {
  const ptrdiff_t N = seg.back();
  const int out = net.out(), hid = net.hidden();
  for (int h = 0; h < net.n_heads(); ++h) {
    const kernels::Mlp& head = net.heads[h];
    const ptrdiff_t n = seg[h + 1] - seg[h];
    const T* W = params + head.W[0].offset;
    T* dH = ws.dh.data() + seg[h] * ws.ld_h;
    const T* dy = dY + seg[h] * ld_dy;
    if (param_grads) {
      // A head with no columns this step still gets its gradient overwritten (beta 0) or kept.
      kernels::linear_backward(dH, ws.ld_h, grads + head.W[0].offset, head.W[0].ld, grads + head.b[0].offset, dy,
                               ld_dy, W, head.W[0].ld, ws.h() + seg[h] * ws.h_ld(), ws.h_ld(), out, hid, n, beta,
                               ws.gemm_threads);
    } else if (n > 0) {
      gemm_wt(dH, ws.ld_h, W, head.W[0].ld, out, 0, hid, dy, ld_dy, n, ws.gemm_threads);
    }
  }
  kernels::activation_backward(ws.dh.data(), ws.ld_h, ws.h(), ws.h_ld(), hid, N, net.activation());
  kernels::mlp_backward(net.trunk, params, grads, ws.trunk, X, ld_x, ws.dh.data(), ws.ld_h, N, dX, ld_dx, beta,
                        param_grads);
}


template <class T>
void headed_input_grad(const HeadedNet& net, const T* params, HeadedWorkspace<T>& ws, const T* dY, ptrdiff_t ld_dy,
                       std::span<const ptrdiff_t> seg, int row0, int rows, T* dX_rows, ptrdiff_t ld_dx) {
  const ptrdiff_t N = seg.back();
  const int out = net.out(), hid = net.hidden();
  for (int h = 0; h < net.n_heads(); ++h) {
    const ptrdiff_t n = seg[h + 1] - seg[h];
    if (n == 0) continue;
    const kernels::TensorView& Wv = net.heads[h].W[0];
    gemm_wt(ws.dh.data() + seg[h] * ws.ld_h, ws.ld_h, params + Wv.offset, Wv.ld, out, 0, hid, dY + seg[h] * ld_dy,
            ld_dy, n, ws.gemm_threads);
  }
  kernels::activation_backward(ws.dh.data(), ws.ld_h, ws.h(), ws.h_ld(), hid, N, net.activation());
  // d loss / d (pre-activation of trunk layer l), from the top layer down to layer 0.
  const auto& w = net.trunk.shape.widths;
  const T* d = ws.dh.data();
  ptrdiff_t ld_d = ws.ld_h;
  int ping = 0;
  for (int l = net.trunk.shape.n_layers() - 1; l >= 1; --l) {
    const kernels::TensorView& Wv = net.trunk.W[l];
    T* d_in = ws.dt[ping].data();
    gemm_wt(d_in, ws.ld_t, params + Wv.offset, Wv.ld, w[l + 1], 0, w[l], d, ld_d, N, ws.gemm_threads);
    kernels::activation_backward(d_in, ws.ld_t, ws.trunk.act(l - 1), ws.trunk.ld(l - 1), w[l], N, net.activation());
    d = d_in;
    ld_d = ws.ld_t;
    ping ^= 1;
  }
  const kernels::TensorView& W0 = net.trunk.W[0];
  gemm_wt(dX_rows, ld_dx, params + W0.offset, W0.ld, w[1], row0, rows, d, ld_d, N, ws.gemm_threads);
}

#define QMP_INSTANTIATE_HEADED(T)                                                                                    \
  template struct HeadedWorkspace<T>;                                                                                \
  template void headed_forward<T>(const HeadedNet&, const T*, HeadedWorkspace<T>&, const T*, ptrdiff_t,              \
                                  std::span<const ptrdiff_t>);                                                       \
  template void headed_backward<T>(const HeadedNet&, const T*, T*, HeadedWorkspace<T>&, const T*, ptrdiff_t,          \
                                   const T*, ptrdiff_t, std::span<const ptrdiff_t>, T*, ptrdiff_t, T, bool);        \
  template void headed_input_grad<T>(const HeadedNet&, const T*, HeadedWorkspace<T>&, const T*, ptrdiff_t,           \
                                     std::span<const ptrdiff_t>, int, int, T*, ptrdiff_t);
QMP_INSTANTIATE_HEADED(float)
QMP_INSTANTIATE_HEADED(double)
#undef QMP_INSTANTIATE_HEADED

}  // namespace qmp::rl
