// The three SAC shapes of the paper's Table 1, shared by our benchmark and its libtorch peer.
#pragma once

namespace qmp::bench {

struct SacShape {
  const char* name;
  int obs_dim, act_dim, batch;
};
inline constexpr SacShape kSacShapes[] = {
    {"maze", 4, 2, 256},
    {"reacher", 15, 6, 32},
    {"manipulation", 25, 4, 256},
};
inline constexpr int kSacTasks[] = {1, 5, 10};
inline constexpr int kSacThreads[] = {1, 2};
inline constexpr int kSacHidden = 256;  // 2 x 256 tanh, actor and critics

}  // namespace qmp::bench
