// bf16 copies of a parameter block's weight matrices in the bf16 kernels' A-operand layout
// (VNNI pairs along k), packed once per change of the weights instead of once per product.
//
// A SAC step reads each critic weight four times (the critic loss forward and backward, the
// actor loss forward and input gradient) and each actor weight three times, and the weights
// change only at the optimiser steps. The packed copy keeps the fp32 master copy's values
// rounded to bf16, exactly what the per-product packing would give, so products from it are bit
// for bit those without it: packing is a cache, never a different computation.
//
// Staleness: the copy records the block's generation (ParamBlock bumps it at every non-const
// access to the parameters), and every use compares the two. A stale or other-backend copy is
// never used: the product then packs per call as without a copy. So a missed refresh costs
// speed, not correctness.
//
// Use: refresh() after the weights change (or before the first products that read them), and
// a UsePackedWeights scope around the products. Inside the scope, kernels::gemm on this
// thread takes the packed copy whenever its A operand is one of the packed matrices (same
// pointer, strides and shape).
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <vector>

#include <Eigen/Core>

#include "kernels/gemm_backend.hpp"
#include "kernels/param_block.hpp"

namespace qmp::kernels {

class PackedWeights {
 public:
  PackedWeights() = default;
  // The block whose 2-D tensors are packed: as W (the forward's A: M = rows, K = cols) and/or
  // as W^T (dX = W^T dY: M = cols, K = rows), where that shape is computed in bf16 (a target
  // network, never differentiated, needs only W). The block must outlive this object and stay
  // where it is.
  explicit PackedWeights(const ParamBlock<float>& block, bool forward = true, bool transposed = true);

  // Repacks when the block's parameters or the active backend changed since the last refresh;
  // otherwise nothing. On a backend with no packed form (fp32) it holds nothing.
  void refresh();

  // The packed A for this operand, or null (not a packed matrix, stale, other backend).
  const uint16_t* find(const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, ptrdiff_t M, ptrdiff_t K) const;

  size_t packed_bytes() const { return panels_.size() * sizeof(uint16_t); }
  int64_t refreshes() const { return refreshes_; }

 private:
  struct Entry {
    size_t offset;  // floats from block params(); the A pointer is params() + offset
    ptrdiff_t rs, cs, M, K;
    size_t panel;  // uint16 elements from panels_.data()
  };
  const ParamBlock<float>* block_ = nullptr;
  std::vector<Entry> entries_;  // every (tensor, orientation) of the block computed in bf16
  std::vector<uint16_t, Eigen::aligned_allocator<uint16_t>> panels_;  // one allocation for the block
  const GemmBackend* backend_ = nullptr;
  uint64_t generation_ = 0;
  bool valid_ = false;
  int64_t refreshes_ = 0;
};

// For its lifetime, products on this thread may take their A operand from these packed copies
// (nested scopes see only the innermost).
class UsePackedWeights {
 public:
  UsePackedWeights(std::initializer_list<const PackedWeights*> packs);
  ~UsePackedWeights();
  UsePackedWeights(const UsePackedWeights&) = delete;
  UsePackedWeights& operator=(const UsePackedWeights&) = delete;

 private:
  const PackedWeights* packs_[4] = {};
  int n_ = 0;
  const UsePackedWeights* prev_;
  friend const uint16_t* find_packed_a(const float*, ptrdiff_t, ptrdiff_t, ptrdiff_t, ptrdiff_t);
};

// The packed copy of this A operand in the calling thread's UsePackedWeights scope, or null.
const uint16_t* find_packed_a(const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, ptrdiff_t M, ptrdiff_t K);

}  // namespace qmp::kernels
