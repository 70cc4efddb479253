#include "kernels/mlp.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kernels/dense.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {

double MlpShape::macs_per_sample() const {
  double m = 0;
  for (size_t l = 0; l + 1 < widths.size(); ++l) m += double(widths[l]) * widths[l + 1];
  return m;
}

Mlp add_mlp(ParamLayout& layout, const MlpShape& shape, const std::string& prefix) {
  if (shape.widths.size() < 2) throw std::invalid_argument("MLP '" + prefix + "' needs at least an input and an output width");
  Mlp net;
  net.shape = shape;
  for (int l = 0; l < shape.n_layers(); ++l) {
    const std::string p = prefix + "l" + std::to_string(l);
    net.W.push_back(layout.add(p + ".W", shape.widths[l + 1], shape.widths[l]));
    net.b.push_back(layout.add(p + ".b", shape.widths[l + 1], 1));
  }
  return net;
}

template <class T>
MlpWorkspace<T>::MlpWorkspace(const MlpShape& shape, ptrdiff_t max_batch) : max_batch_(max_batch) {
  size_t total = 0;
  ptrdiff_t max_width = 0;
  for (int l = 0; l < shape.n_layers(); ++l) {
    const ptrdiff_t w = shape.widths[l + 1];
    const ptrdiff_t ld = padded_ld(w);
    act_offset_.push_back(total);
    act_ld_.push_back(ld);
    total += static_cast<size_t>(ld * max_batch);
    max_width = std::max(max_width, w);
  }
  max_width = std::max<ptrdiff_t>(max_width, shape.in());
  acts_.assign(total, T(0));
  delta_ld_ = padded_ld(max_width);
  delta_[0].assign(static_cast<size_t>(delta_ld_ * max_batch), T(0));
  delta_[1].assign(static_cast<size_t>(delta_ld_ * max_batch), T(0));
}

namespace {

template <class T, bool kRef>
void forward_impl(const Mlp& net, const T* params, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x, ptrdiff_t B,
                  Activation output_f) {
  if (B > ws.max_batch()) throw std::invalid_argument("mlp_forward: batch exceeds the workspace's max_batch");
  const auto& w = net.shape.widths;
  const T* in = X;
  ptrdiff_t ld_in = ld_x;
  for (int l = 0; l < net.shape.n_layers(); ++l) {
    const TensorView& Wv = net.W[l];
    T* out = ws.act(l);
    const Activation f = l + 1 < net.shape.n_layers() ? net.shape.hidden_activation : output_f;
    if constexpr (kRef) {
      linear_forward_ref(out, ws.ld(l), params + Wv.offset, Wv.ld, params + net.b[l].offset, in, ld_in, w[l + 1], w[l], B);
      activation_forward_ref(out, ws.ld(l), w[l + 1], B, f);
    } else {
      linear_forward(out, ws.ld(l), params + Wv.offset, Wv.ld, params + net.b[l].offset, in, ld_in, w[l + 1], w[l], B,
                     ws.gemm_threads(), f);
    }
    in = out;
    ld_in = ws.ld(l);
  }
}

template <class T, bool kRef>
void backward_impl(const Mlp& net, const T* params, T* grads, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                   const T* dY, ptrdiff_t ld_dy, ptrdiff_t B, T* dX, ptrdiff_t ld_dx, T beta, bool param_grads) {
  const auto& w = net.shape.widths;
  const int L = net.shape.n_layers();
  const T* d_out = dY;  // d(loss)/d(pre-activation output of layer l)
  ptrdiff_t ld_d = ld_dy;
  int ping = 0;
  for (int l = L - 1; l >= 0; --l) {
    const T* in = l == 0 ? X : ws.act(l - 1);
    const ptrdiff_t ld_in = l == 0 ? ld_x : ws.ld(l - 1);
    T* d_in = l == 0 ? dX : ws.delta(ping);
    const ptrdiff_t ld_d_in = l == 0 ? ld_dx : ws.delta_ld();
    const TensorView& Wv = net.W[l];
    const T* Wp = params + Wv.offset;
    if (param_grads) {
      T* dW = grads + Wv.offset;
      T* db = grads + net.b[l].offset;
      if constexpr (kRef)
        linear_backward_ref(d_in, ld_d_in, dW, Wv.ld, db, d_out, ld_d, Wp, Wv.ld, in, ld_in, w[l + 1], w[l], B, beta);
      else
        linear_backward(d_in, ld_d_in, dW, Wv.ld, db, d_out, ld_d, Wp, Wv.ld, in, ld_in, w[l + 1], w[l], B, beta,
                        ws.gemm_threads());
    } else if (d_in) {
      linear_backward_input(d_in, ld_d_in, Wp, Wv.ld, d_out, ld_d, w[l + 1], w[l], B, ws.gemm_threads());
    }
    if (l > 0) {
      activation_backward(d_in, ld_d_in, in, ld_in, w[l], B, net.shape.hidden_activation);
      d_out = d_in;
      ld_d = ld_d_in;
      ping ^= 1;
    }
  }
}

}  // namespace

template <class T>
void mlp_forward(const Mlp& net, const T* params, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x, ptrdiff_t B,
                 Activation output_f) {
  forward_impl<T, false>(net, params, ws, X, ld_x, B, output_f);
}
template <class T>
void mlp_forward_ref(const Mlp& net, const T* params, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x, ptrdiff_t B) {
  forward_impl<T, true>(net, params, ws, X, ld_x, B, Activation::kIdentity);
}
template <class T>
void mlp_backward(const Mlp& net, const T* params, T* grads, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                  const T* dY, ptrdiff_t ld_dy, ptrdiff_t B, T* dX, ptrdiff_t ld_dx, T beta, bool param_grads) {
  backward_impl<T, false>(net, params, grads, ws, X, ld_x, dY, ld_dy, B, dX, ld_dx, beta, param_grads);
}
template <class T>
void mlp_backward_ref(const Mlp& net, const T* params, T* grads, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                      const T* dY, ptrdiff_t ld_dy, ptrdiff_t B, T* dX, ptrdiff_t ld_dx, T beta) {
  backward_impl<T, true>(net, params, grads, ws, X, ld_x, dY, ld_dy, B, dX, ld_dx, beta, true);
}

template <class T>
void mlp_forward_many(std::span<const Mlp> nets, std::span<const T* const> params, std::span<MlpWorkspace<T>> ws,
                      std::span<const T* const> X, ptrdiff_t ld_x, ptrdiff_t B) {
  const int n = static_cast<int>(nets.size());
  if (n == 1) {  // one network: its products may use the threads instead
    mlp_forward(nets[0], params[0], ws[0], X[0], ld_x, B);
    return;
  }
#pragma omp parallel for schedule(static)
  for (int t = 0; t < n; ++t) mlp_forward(nets[t], params[t], ws[t], X[t], ld_x, B);
}

template <class T>
void mlp_backward_many(std::span<const Mlp> nets, std::span<const T* const> params, std::span<T* const> grads,
                       std::span<MlpWorkspace<T>> ws, std::span<const T* const> X, ptrdiff_t ld_x,
                       std::span<const T* const> dY, ptrdiff_t ld_dy, ptrdiff_t B) {
  const int n = static_cast<int>(nets.size());
  if (n == 1) {
    mlp_backward(nets[0], params[0], grads[0], ws[0], X[0], ld_x, dY[0], ld_dy, B, static_cast<T*>(nullptr), 0);
    return;
  }
#pragma omp parallel for schedule(static)
  for (int t = 0; t < n; ++t)
    mlp_backward(nets[t], params[t], grads[t], ws[t], X[t], ld_x, dY[t], ld_dy, B, static_cast<T*>(nullptr), 0);
}

void mlp_init_uniform(const Mlp& net, float* params, uint64_t seed, uint64_t stream) {
  RngStream rng(seed, stream);
  for (int l = 0; l < net.shape.n_layers(); ++l) {
    const float bound = 1.0f / std::sqrt(static_cast<float>(net.shape.widths[l]));
    const TensorView& W = net.W[l];
    for (ptrdiff_t c = 0; c < W.cols; ++c) rng.fill_uniform(params + W.offset + c * W.ld, W.rows, -bound, bound);
    rng.fill_uniform(params + net.b[l].offset, net.b[l].rows, -bound, bound);
  }
}

#define QMP_INSTANTIATE_MLP(T)                                                                                        \
  template class MlpWorkspace<T>;                                                                                     \
  template void mlp_forward<T>(const Mlp&, const T*, MlpWorkspace<T>&, const T*, ptrdiff_t, ptrdiff_t, Activation);   \
  template void mlp_forward_ref<T>(const Mlp&, const T*, MlpWorkspace<T>&, const T*, ptrdiff_t, ptrdiff_t);           \
  template void mlp_backward<T>(const Mlp&, const T*, T*, MlpWorkspace<T>&, const T*, ptrdiff_t, const T*, ptrdiff_t, \
                                ptrdiff_t, T*, ptrdiff_t, T, bool);                                                   \
  template void mlp_backward_ref<T>(const Mlp&, const T*, T*, MlpWorkspace<T>&, const T*, ptrdiff_t, const T*,        \
                                    ptrdiff_t, ptrdiff_t, T*, ptrdiff_t, T);                                          \
  template void mlp_forward_many<T>(std::span<const Mlp>, std::span<const T* const>, std::span<MlpWorkspace<T>>,      \
                                    std::span<const T* const>, ptrdiff_t, ptrdiff_t);                                 \
  template void mlp_backward_many<T>(std::span<const Mlp>, std::span<const T* const>, std::span<T* const>,            \
                                     std::span<MlpWorkspace<T>>, std::span<const T* const>, ptrdiff_t,                \
                                     std::span<const T* const>, ptrdiff_t, ptrdiff_t);
QMP_INSTANTIATE_MLP(float)
QMP_INSTANTIATE_MLP(double)
#undef QMP_INSTANTIATE_MLP

}  // namespace qmp::kernels
