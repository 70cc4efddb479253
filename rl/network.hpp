// Networks for T tasks as "trunk + heads" over one parameter block, so that the three variants
// the methods need run through one code path:
//   separate:  one network per task      -> per unit: 1 trunk, 1 head, batch from its task
//   shared:    one network for all tasks -> one unit: 1 trunk, 1 head, batch pooled over tasks
//   multihead: shared trunk, head per task -> one unit: 1 trunk, T heads, one batch segment each
// The trunk is every hidden layer (activation applied to its output too); a head is the final
// linear layer. Head h acts on the columns [seg[h], seg[h+1]) of the batch.
//
// Shapes: X (in x N), H = trunk(X) (hidden x N), Y (out x N), all column-major.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "kernels/mlp.hpp"
#include "kernels/param_block.hpp"

namespace qmp::rl {

enum class NetVariant { kSeparate, kShared, kMultihead };

// "separate" | "shared" | "multihead"; throws naming the field and the accepted values.
NetVariant parse_net_variant(const std::string& s);
const char* net_variant_name(NetVariant v);

struct HeadedNet {
  kernels::Mlp trunk;               // widths {in, h_1, ..., h_L}; activation on every layer
  std::vector<kernels::Mlp> heads;  // (n_heads) widths {h_L, out}, linear
  int in() const { return trunk.shape.in(); }
  int hidden() const { return trunk.shape.out(); }
  int out() const { return heads.front().shape.out(); }
  int n_heads() const { return static_cast<int>(heads.size()); }
  kernels::Activation activation() const { return trunk.shape.hidden_activation; }
  // Multiply-adds of one forward pass per sample (trunk + one head).
  double macs_per_sample() const { return trunk.shape.macs_per_sample() + heads.front().shape.macs_per_sample(); }
};

// Registers "<prefix>trunk.l<k>.{W,b}" and "<prefix>head<h>.l0.{W,b}"; hidden must be non-empty.
HeadedNet add_headed_net(kernels::ParamLayout& layout, int in, const std::vector<int>& hidden, int out,
                         kernels::Activation act, int n_heads, const std::string& prefix);

// PyTorch nn.Linear default init (U(+-1/sqrt(fan_in))) for every tensor of the net.
void init_headed_net(const HeadedNet& net, float* params, uint64_t seed, uint64_t stream);

// Activations and scratch for one net over up to max_cols columns.
template <class T>
struct HeadedWorkspace {
  HeadedWorkspace() = default;
  HeadedWorkspace(const HeadedNet& net, ptrdiff_t max_cols);
  kernels::MlpWorkspace<T> trunk;
  std::vector<T> y;   // (out x max_cols), ld_y
  std::vector<T> dh;  // (hidden x max_cols), ld_h: d loss / d H
  std::vector<T> dt[2];  // (max hidden width x max_cols), ld_t: input-gradient ping-pong
  ptrdiff_t ld_y = 0, ld_h = 0, ld_t = 0;
  // Threads each product may split across when called outside a parallel region (a unit that
  // has the machine to itself). The kernels make results independent of it.
  void set_gemm_threads(int n) {
    trunk.set_gemm_threads(n);
    gemm_threads = trunk.gemm_threads();
  }
  int gemm_threads = 1;
  const T* h() const { return trunk.output(); }
  ptrdiff_t h_ld() const { return trunk.output_ld(); }
};

// ws.y = net(X); seg has n_heads + 1 column offsets, seg.back() = N.
template <class T>
void headed_forward(const HeadedNet& net, const T* params, HeadedWorkspace<T>& ws, const T* X, ptrdiff_t ld_x,
                    std::span<const ptrdiff_t> seg);

// After headed_forward on the same X: grads = beta grads + d loss / d params (when
// param_grads), and dX = d loss / dX (when dX is non-null). dY: (out x N).
template <class T>
void headed_backward(const HeadedNet& net, const T* params, T* grads, HeadedWorkspace<T>& ws, const T* X,
                     ptrdiff_t ld_x, const T* dY, ptrdiff_t ld_dy, std::span<const ptrdiff_t> seg, T* dX,
                     ptrdiff_t ld_dx, T beta, bool param_grads);

// After headed_forward on the same X: dX_rows = d loss / dX for the input rows
// [row0, row0 + rows) only, no parameter gradients (dQ/da for the actor loss: the critic's
// state rows are never needed). dX_rows: (rows x N), ld ld_dx.
template <class T>
void headed_input_grad(const HeadedNet& net, const T* params, HeadedWorkspace<T>& ws, const T* dY, ptrdiff_t ld_dy,
                       std::span<const ptrdiff_t> seg, int row0, int rows, T* dX_rows, ptrdiff_t ld_dx);

}  // namespace qmp::rl
