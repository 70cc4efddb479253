#include "kernels/packed_weights.hpp"

#include <iterator>
#include <stdexcept>
#include <utility>

namespace qmp::kernels {

PackedWeights::PackedWeights(const ParamBlock<float>& block, bool forward, bool transposed) : block_(&block) {
  for (const TensorView& t : block.layout().tensors()) {
    if (t.cols < 2) continue;  // biases and other vectors
    // W as the forward's A (column-major, M = rows, K = cols) and W^T as dX's (M = cols, K = rows).
    // Only the shapes a bf16 backend computes in bf16: the others never reach a packed kernel.
    if (forward && bf16_suits(t.rows, t.cols)) entries_.push_back({t.offset, 1, t.ld, t.rows, t.cols, 0});
    if (transposed && bf16_suits(t.cols, t.rows)) entries_.push_back({t.offset, t.ld, 1, t.cols, t.rows, 0});
  }
}

void PackedWeights::refresh() {
  if (!block_) return;
  const GemmBackend& b = active_gemm_backend();
  if (valid_ && backend_ == &b && generation_ == block_->generation()) return;
  backend_ = &b;
  valid_ = false;
  if (!b.pack_a) {
    panels_.clear();
    return;
  }
  size_t total = 0;
  for (Entry& e : entries_) {
    e.panel = total;
    total += size_t(b.packed_a_elements(e.M, e.K));
  }
  if (panels_.size() < total) panels_.resize(total);
  const float* params = std::as_const(*block_).params();
  for (const Entry& e : entries_) b.pack_a(e.M, e.K, params + e.offset, e.rs, e.cs, panels_.data() + e.panel);
  generation_ = block_->generation();
  valid_ = true;
  ++refreshes_;
}

const uint16_t* PackedWeights::find(const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, ptrdiff_t M, ptrdiff_t K) const {
  if (!valid_ || backend_ != &active_gemm_backend() || generation_ != block_->generation()) return nullptr;
  const float* params = std::as_const(*block_).params();
  if (A < params || A >= params + block_->size()) return nullptr;
  const size_t offset = size_t(A - params);
  for (const Entry& e : entries_)
    if (e.offset == offset && e.rs == rs_a && e.cs == cs_a && e.M == M && e.K == K) return panels_.data() + e.panel;
  return nullptr;
}

namespace {
thread_local const UsePackedWeights* t_scope = nullptr;
}  // namespace

UsePackedWeights::UsePackedWeights(std::initializer_list<const PackedWeights*> packs) : prev_(t_scope) {
  if (packs.size() > std::size(packs_)) throw std::logic_error("UsePackedWeights: at most 4 packed blocks per scope");
  for (const PackedWeights* p : packs)
    if (p) packs_[n_++] = p;
  t_scope = this;
}

UsePackedWeights::~UsePackedWeights() { t_scope = prev_; }

const uint16_t* find_packed_a(const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, ptrdiff_t M, ptrdiff_t K) {
  const UsePackedWeights* s = t_scope;
  if (!s) return nullptr;
  for (int i = 0; i < s->n_; ++i)
    if (const uint16_t* p = s->packs_[i]->find(A, rs_a, cs_a, M, K)) return p;
  return nullptr;
}

}  // namespace qmp::kernels
