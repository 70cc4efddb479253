// Multilayer perceptrons as views into a parameter block, and evaluation of many networks of
// one shape (T task networks) forward and backward.
//
// Shapes: X (in x B); hidden layer l: A_l (width_l x B) = act(W_l A_{l-1} + b_l);
// the output layer is linear: Y (out x B).
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "kernels/linear.hpp"
#include "kernels/param_block.hpp"

namespace qmp::kernels {

struct MlpShape {
  std::vector<int> widths;  // {in, hidden..., out}; at least {in, out}
  Activation hidden_activation = Activation::kTanh;

  int in() const { return widths.front(); }
  int out() const { return widths.back(); }
  int n_layers() const { return static_cast<int>(widths.size()) - 1; }
  // Multiply-adds of one forward pass per sample (2 flops each).
  double macs_per_sample() const;
};

// Where one network's tensors live in its block.
struct Mlp {
  MlpShape shape;
  std::vector<TensorView> W, b;  // (n_layers): W[l] (widths[l+1] x widths[l]), b[l] (widths[l+1])
};

// Registers an MLP's tensors ("<prefix>l<k>.W", "<prefix>l<k>.b") in a layout.
Mlp add_mlp(ParamLayout& layout, const MlpShape& shape, const std::string& prefix);

// Activations kept from the forward pass for the backward pass, and backward scratch.
template <class T>
class MlpWorkspace {
 public:
  MlpWorkspace() = default;
  MlpWorkspace(const MlpShape& shape, ptrdiff_t max_batch);

  ptrdiff_t max_batch() const { return max_batch_; }
  T* act(int l) { return acts_.data() + act_offset_[l]; }  // layer l's output, (width x B)
  const T* act(int l) const { return acts_.data() + act_offset_[l]; }
  ptrdiff_t ld(int l) const { return act_ld_[l]; }
  const T* output() const { return act(static_cast<int>(act_ld_.size()) - 1); }
  T* output() { return act(static_cast<int>(act_ld_.size()) - 1); }
  ptrdiff_t output_ld() const { return act_ld_.back(); }
  T* delta(int k) { return delta_[k].data(); }  // two ping-pong (max_width x B) blocks
  ptrdiff_t delta_ld() const { return delta_ld_; }
  // Threads one network's products may split across (when not already inside a parallel
  // region, e.g. a single large network on 2 cores). Results do not depend on it.
  int gemm_threads() const { return gemm_threads_; }
  void set_gemm_threads(int n) { gemm_threads_ = n < 1 ? 1 : n; }

 private:
  ptrdiff_t max_batch_ = 0;
  std::vector<T> acts_;
  std::vector<size_t> act_offset_;
  std::vector<ptrdiff_t> act_ld_;
  std::vector<T> delta_[2];
  ptrdiff_t delta_ld_ = 0;
  int gemm_threads_ = 1;
};

// Forward: ws.output() = mlp(X). X: (in x B) with leading dimension ld_x. `output_f` is applied
// to the output layer too (a trunk whose output feeds heads is itself a hidden layer); each
// layer's activation is fused into its product.
template <class T>
void mlp_forward(const Mlp& net, const T* params, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x, ptrdiff_t B,
                 Activation output_f = Activation::kIdentity);

// Backward after mlp_forward on the same X: grads = beta grads + d(loss)/d(params), given
// dY = d(loss)/d(output) (out x B). When dX is non-null it receives d(loss)/dX (in x B).
// When `param_grads` is false, only dX is computed (e.g. the actor loss through a critic).
template <class T>
void mlp_backward(const Mlp& net, const T* params, T* grads, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                  const T* dY, ptrdiff_t ld_dy, ptrdiff_t B, T* dX, ptrdiff_t ld_dx, T beta = T(0),
                  bool param_grads = true);

// Many networks of one shape, one thread per network at a time (OpenMP across networks;
// each product single-threaded, which measured faster here than splitting products, and
// keeps every network's result independent of the thread count). Inputs per network.
template <class T>
void mlp_forward_many(std::span<const Mlp> nets, std::span<const T* const> params, std::span<MlpWorkspace<T>> ws,
                      std::span<const T* const> X, ptrdiff_t ld_x, ptrdiff_t B);
template <class T>
void mlp_backward_many(std::span<const Mlp> nets, std::span<const T* const> params, std::span<T* const> grads,
                       std::span<MlpWorkspace<T>> ws, std::span<const T* const> X, ptrdiff_t ld_x,
                       std::span<const T* const> dY, ptrdiff_t ld_dy, ptrdiff_t B);

// Reference twin: the same network through linear_*_ref, for tests.
template <class T>
void mlp_forward_ref(const Mlp& net, const T* params, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x, ptrdiff_t B);
template <class T>
void mlp_backward_ref(const Mlp& net, const T* params, T* grads, MlpWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                      const T* dY, ptrdiff_t ld_dy, ptrdiff_t B, T* dX, ptrdiff_t ld_dx, T beta = T(0));

// Fills W with U(-1/sqrt(in), 1/sqrt(in)) (PyTorch's nn.Linear default) and b likewise.
void mlp_init_uniform(const Mlp& net, float* params, uint64_t seed, uint64_t stream);

}  // namespace qmp::kernels
