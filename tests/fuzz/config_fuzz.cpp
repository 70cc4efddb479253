// Fuzz target: a train config / preset (rl/config), applied as the CLI applies a preset (with
// one method's [method.<name>] table), then validated as the CLI validates it; a config that
// passes must write out as TOML that reads back to the same config. Its only error is
// std::invalid_argument, on one line.
#include <cctype>
#include <stdexcept>
#include <string>

#include "driver/fuzz_driver.hpp"
#include "rl/config/train_config.hpp"

namespace {
// -0.0 is written "-0", which TOML reads as the integer 0: the same value, another spelling.
std::string without_negative_zero(std::string s) {
  for (size_t p = s.find("-0"); p != std::string::npos; p = s.find("-0", p + 1)) {
    const char prev = p > 0 ? s[p - 1] : '\n', next = p + 2 < s.size() ? s[p + 2] : ' ';
    const bool a_value = prev == ' ' || prev == '[' || prev == ',';  // not a key at a line start
    if (a_value && !std::isalnum(static_cast<unsigned char>(next)) && next != '.') s.erase(p, 1);
  }
  return s;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace qmp::rl;
  const std::string text(reinterpret_cast<const char*>(data), size);
  // The method table applied depends on the input, so each preset's tables get their turn.
  static const char* kMethods[] = {"", "qmp", "shared", "dnc-reg", "qmp-domain", "nope"};
  const std::string method = kMethods[size % std::size(kMethods)];
  TrainConfig cfg;
  try {
    apply_toml(cfg, text, "fuzz.toml", method);
    cfg.validate();
    // The trainer's one check beyond validate() (rl/trainer/trainer.cpp).
    if (cfg.train.steps_per_update % cfg.env.n_per_task != 0) throw std::invalid_argument("steps_per_update");
  } catch (const std::invalid_argument& e) {
    qmp::fuzz::expect_one_line(e.what());
    qmp::fuzz::note_outcome(e.what());
    return 0;
  }
  qmp::fuzz::note_outcome("valid");
  // A run's config.toml is to_toml(); --resume reads it back. It must mean the same config.
  const std::string written = cfg.to_toml();
  TrainConfig again;
  try {
    apply_toml(again, written, "config.toml");
    again.validate();
  } catch (const std::invalid_argument& e) {
    qmp::fuzz::fail(std::string("a valid config's config.toml does not read back: ") + e.what() + "\n" + written);
  }
  if (again.to_toml() != without_negative_zero(written)) qmp::fuzz::fail("config.toml does not round-trip:\n" + written + "\n---\n" + again.to_toml());
  return 0;
}
