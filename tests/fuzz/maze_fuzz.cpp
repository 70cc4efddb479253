// Fuzz target: a maze layout + task file (sim/maze), parsed, then an env instance of its last task
// built and stepped at full thrust both ways. The parser's only error is
// MazeFileError, on one line; a model it accepts must build its Box2D world and step.
#include <memory>
#include <string>
#include <vector>

#include "driver/fuzz_driver.hpp"
#include "sim/maze/maze_env.hpp"
#include "sim/maze/maze_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace qmp::sim;
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::shared_ptr<const MazeModel> model;
  try {
    model = std::make_shared<const MazeModel>(parse_maze_model(text, "fuzz.toml"));
  } catch (const MazeFileError& e) {
    qmp::fuzz::expect_one_line(e.what());
    qmp::fuzz::note_outcome(e.what());
    return 0;
  }
  qmp::fuzz::note_outcome("parsed");
  if (model->n_task() == 0) return 0;
  // One instance (one Box2D world) of the last task: a world per task would cost 4x for little.
  const std::vector<int> task_of_instance = {model->n_task() - 1};
  MazeEnv env(model, task_of_instance, /*seed=*/0);
  env.set_threads(1);
  env.reset_all();
  std::vector<float> actions(2 * task_of_instance.size());
  for (int step = 0; step < 4; ++step) {
    for (size_t i = 0; i < actions.size(); ++i) actions[i] = (step + i) % 2 ? 1.0f : -1.0f;
    env.step(actions.data());
  }
  return 0;
}
