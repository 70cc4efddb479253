// Forced include (-include) for GCC 12.1 and 12.2 only; see the top-level CMakeLists.txt.
//
// Their AVX-512 intrinsics pass a deliberately self-initialised `__Y` (_mm512_undefined_ps and
// friends) as the unused merge source, and GCC then warns "'__Y' is used uninitialized" inside
// its own header at every inlined use (GCC PR 105593, fixed in 12.3): about 1,400 warnings per
// build. Reading <immintrin.h> here, first, with those two warnings off silences the header's own
// lines only; qmp's code keeps both warnings.
#pragma once
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
