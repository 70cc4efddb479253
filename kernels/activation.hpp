// The hidden-layer nonlinearities, shared by the layer kernels and the GEMM's fused epilogue.
#pragma once

namespace qmp::kernels {

enum class Activation { kIdentity, kTanh, kRelu };

}  // namespace qmp::kernels
