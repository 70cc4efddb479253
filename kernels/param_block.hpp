// One allocation per parameter block: parameters, gradients and the two Adam moments each
// live in one contiguous section, with a view (offset, shape, leading dimension) per tensor.
// The optimizer is one flat loop, a checkpoint is one write, a hash is one pass.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace qmp::kernels {

struct TensorView {
  size_t offset = 0;     // floats from the start of a section; a multiple of 16 (64 bytes)
  ptrdiff_t rows = 0, cols = 0;
  ptrdiff_t ld = 0;      // column stride; padded so that columns do not alias in cache
  size_t size() const { return static_cast<size_t>(ld) * cols; }
};

class ParamLayout {
 public:
  // Adds a (rows x cols) column-major tensor; vectors are (rows x 1). Returns its view.
  TensorView add(const std::string& name, ptrdiff_t rows, ptrdiff_t cols);
  size_t size() const { return size_; }  // floats per section, padding included
  const std::vector<TensorView>& tensors() const { return tensors_; }
  const std::vector<std::string>& names() const { return names_; }

 private:
  std::vector<TensorView> tensors_;
  std::vector<std::string> names_;
  size_t size_ = 0;
};

// Sections of one 64-byte-aligned allocation. Padding is zero and stays zero: kernels write
// only inside (rows x cols), and Adam maps a zero gradient to a zero step.
template <class T>
class ParamBlock {
 public:
  ParamBlock() = default;
  explicit ParamBlock(ParamLayout layout);

  const ParamLayout& layout() const { return layout_; }
  size_t size() const { return layout_.size(); }
  // Non-const access to the parameters counts as a change (generation() moves on), so that
  // copies derived from them (kernels/packed_weights.hpp) know when they are stale. Read through
  // a const block (std::as_const) where nothing is written.
  T* params() {
    ++generation_;
    return base(0);
  }
  const T* params() const { return base(0); }
  T* grads() { return base(1); }
  const T* grads() const { return base(1); }
  T* adam_m() { return base(2); }
  T* adam_v() { return base(3); }
  const T* adam_m() const { return base(2); }
  const T* adam_v() const { return base(3); }
  T* param(const TensorView& t) { return params() + t.offset; }  // a change, as params()
  T* grad(const TensorView& t) { return grads() + t.offset; }
  const T* param(const TensorView& t) const { return params() + t.offset; }
  const T* grad(const TensorView& t) const { return grads() + t.offset; }

  // The whole allocation (4 sections) as one span of floats, for checkpoints and hashing.
  T* raw() {
    ++generation_;
    return base(0);
  }
  const T* raw() const { return base(0); }
  size_t raw_size() const { return 4 * layout_.size(); }

  int64_t adam_steps = 0;  // Adam's t, for bias correction
  uint64_t generation() const { return generation_; }

  void zero_grads();

 private:
  struct FreeAligned {
    void operator()(T* p) const;
  };
  T* base(int section) const { return data_.get() + section * layout_.size(); }
  ParamLayout layout_;
  std::unique_ptr<T[], FreeAligned> data_;
  uint64_t generation_ = 0;
};

// FNV-1a over the bytes of a float block: the determinism tests compare these.
uint64_t hash_bytes(const void* data, size_t bytes, uint64_t h = 0xcbf29ce484222325ull);

}  // namespace qmp::kernels
