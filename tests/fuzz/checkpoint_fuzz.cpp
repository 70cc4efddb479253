// Fuzz target: a checkpoint file (rl/trainer/checkpoint_state.hpp), read as `qmp train --resume`
// reads it into a learner and buffers of the seed run's shapes (the point task, qmp, 8 x 8
// networks, corpus/checkpoint/). Inputs that begin like a checkpoint ("QMPCK") are whole files,
// whose checksum a mutation almost always breaks; the others are payloads that the target seals
// first, so mutations reach the readers behind the checksum. Errors are std::runtime_error (or
// invalid_argument from the stored config), on one line.
//
// The seed, whole (.ckpt) and without its 24-byte envelope (.payload), is the checkpoint of
//   qmp train --env point --method qmp --env-steps 400 --set sac.hidden=[8,8] --set sac.batch_size=8
//             --set train.replay_capacity=64 --set train.min_buffer=32 --set eval.interval=200
//             --set eval.episodes=1 --out DIR   (one command)
// Regenerate both when the format changes; tests/common/checkpoint_seed.hpp has its shapes. The -v3.ckpt seed is
// the same run in format 3 (no training sessions), which this qmp still reads.
#include <stdexcept>
#include <string>
#include <vector>

#include "common/checkpoint_seed.hpp"
#include "driver/fuzz_driver.hpp"
#include "rl/config/train_config.hpp"
#include "rl/io/checkpoint.hpp"
#include "rl/trainer/checkpoint_state.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static qmp::test::SeedRunLearner learner;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::string file = bytes.rfind("QMPCK", 0) == 0 ? bytes : qmp::rl::io::seal_checkpoint(bytes);
  try {
    qmp::rl::read_checkpoint(file, "fuzz.ckpt", *learner.sac, learner.replay, [](const qmp::rl::CheckpointState& head) {
      qmp::rl::TrainConfig stored;
      qmp::rl::apply_toml(stored, head.config_toml, "fuzz.ckpt (its stored config)");
    });
  } catch (const std::exception& e) {  // runtime_error from the readers, invalid_argument from the config
    qmp::fuzz::expect_one_line(e.what());
    qmp::fuzz::note_outcome(e.what());
    return 0;
  }
  qmp::fuzz::note_outcome("loaded");
  return 0;
}
