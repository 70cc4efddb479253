// Fuzz target: an MJCF model, loaded (sim/mjcf), then built into the engine and stepped. The
// loader's only error is MjcfError, on one line; a model it accepts must build an Engine
// (the engine's own check_model agreeing with the loader) and step without a sanitizer report.
#include <string>
#include <string_view>

#include "driver/fuzz_driver.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/mjcf/mjcf.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace qmp::sim;
  const std::string xml(reinterpret_cast<const char*>(data), size);
  qmp::kernels::ArticulatedModel model;
  try {
    model = mjcf::load_mjcf_string(xml, "fuzz.xml");
  } catch (const mjcf::MjcfError& e) {
    qmp::fuzz::expect_one_line(e.what());
    // The loader's final check_model is a backstop: it firing means a per-attribute check is missing.
    if (std::string_view(e.what()).find("articulated model:") != std::string_view::npos)
      qmp::fuzz::fail(std::string("the loader's checks let through a model check_model refuses: ") + e.what());
    qmp::fuzz::note_outcome(e.what());
    return 0;
  }
  qmp::fuzz::note_outcome("loaded");
  const articulated::Engine engine(model);  // a ModelError here escapes: the loader let a bad model through
  articulated::BatchData d(engine, 2);
  for (int k = 0; k < d.nu; ++k) {
    d.ctrl(k, 0) = 1.0f;
    d.ctrl(k, 1) = -1.0f;
  }
  engine.step(d, /*enforce_limits=*/true, /*threads=*/1, /*n_steps=*/3);
  engine.forward(d, /*implicit_damping=*/false, 1);
  engine.site_positions(d, 1);
  return 0;
}
