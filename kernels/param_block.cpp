#include "kernels/param_block.hpp"

#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>

#include "kernels/dense.hpp"

namespace qmp::kernels {

TensorView ParamLayout::add(const std::string& name, ptrdiff_t rows, ptrdiff_t cols) {
  if (rows <= 0 || cols <= 0) throw std::invalid_argument("ParamLayout: tensor '" + name + "' has an empty shape");
  TensorView t;
  t.offset = size_;
  t.rows = rows;
  t.cols = cols;
  t.ld = cols == 1 ? rows : padded_ld(rows);
  size_ += static_cast<size_t>(round_up(static_cast<ptrdiff_t>(t.size()), kLineFloats));
  tensors_.push_back(t);
  names_.push_back(name);
  return t;
}

template <class T>
ParamBlock<T>::ParamBlock(ParamLayout layout) : layout_(std::move(layout)) {
  const size_t bytes = std::max<size_t>(4 * layout_.size() * sizeof(T), 64);
  void* p = std::aligned_alloc(64, round_up(static_cast<ptrdiff_t>(bytes), 64));
  if (!p) throw std::bad_alloc();
  std::memset(p, 0, bytes);
  data_.reset(static_cast<T*>(p));
}

template <class T>
void ParamBlock<T>::FreeAligned::operator()(T* p) const {
  std::free(p);
}

template <class T>
void ParamBlock<T>::zero_grads() {
  std::memset(grads(), 0, layout_.size() * sizeof(T));
}

template class ParamBlock<float>;
template class ParamBlock<double>;

uint64_t hash_bytes(const void* data, size_t bytes, uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < bytes; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

}  // namespace qmp::kernels
