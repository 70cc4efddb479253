// The checkpoint file's envelope: a magic with the format version, the payload's size and a
// checksum over it, so a flipped byte or a cut file is refused before anything is read.
#pragma once

#include <cstdint>
#include <string>

namespace qmp::rl::io {

// Versions: 1 (FP32 only) and 2 (+ the GEMM backend) had neither size nor checksum; they are
// still read, unverified. 3 adds the envelope; 4 (the same envelope) adds the list of the
// sessions that trained the run (rl/trainer/checkpoint_state.hpp).
inline constexpr int kCheckpointVersion = 4;
inline constexpr int kFirstEnvelopeVersion = 3;

struct CheckpointPayload {
  int version = 0;
  std::string payload;  // everything after the envelope
};

// The payload wrapped in the current envelope (XXH3-64 over the payload).
std::string seal_checkpoint(const std::string& payload);
// Checks the envelope of a checkpoint file's bytes; throws naming `path` and what is wrong (not a
// qmp checkpoint, a version this build does not know, cut short, checksum mismatch).
CheckpointPayload open_checkpoint(const std::string& bytes, const std::string& path);

}  // namespace qmp::rl::io
