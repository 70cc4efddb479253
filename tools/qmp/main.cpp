// qmp: batched multi-task RL simulator and learner. One binary, one subcommand per file.
#include <cstdio>
#include <new>
#include <string>

#include "rl/io/run_lock.hpp"
#include "sim/io/text_file.hpp"
#include "tools/qmp/commands.hpp"

// An error is one line: control characters echoed from the input (a newline in a --set value,
// a layout, a path) are shown escaped, so logs and scripts see one line per error.
using qmp::sim::io::one_line;

int main(int argc, char** argv) {
  CLI::App app{"qmp: GPU-free batched simulation and learning for multi-task RL (Q-switch Mixture of Policies)"};
  app.name("qmp");
  app.require_subcommand(1);
  app.fallthrough(false);
  // One line, naming what was wrong, then a non-zero exit (CLI11's exit codes).
  app.failure_message([](const CLI::App* failed, const CLI::Error& e) {
    std::string where = failed && failed->get_parent() ? "qmp " + failed->get_name() : "qmp";
    return where + ": error: " + one_line(e.what()) + " (see '" + where + " --help')\n";
  });

  qmp::cli::add_info_command(app);
  qmp::cli::add_eval_command(app);
  qmp::cli::add_train_command(app);
  qmp::cli::add_report_command(app);
  qmp::cli::add_sweep_command(app);
  qmp::cli::add_model_command(app);

  // CLI11 reports a mistyped command as "a subcommand is required"; name it instead.
  if (argc > 1 && argv[1][0] != '-') {
    std::string known;
    bool found = false;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      found |= sub->get_name() == argv[1];
      known += (known.empty() ? "" : ", ") + sub->get_name();
    }
    if (!found) {
      std::fprintf(stderr, "qmp: error: unknown command '%s' (expected one of: %s; see 'qmp --help')\n",
                   one_line(argv[1]).c_str(), known.c_str());
      return 2;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const qmp::rl::io::RunInUseError& e) {
    std::fprintf(stderr, "qmp: error: %s\n", one_line(e.what()).c_str());
    return qmp::rl::io::kExitRunInUse;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "qmp: error: out of memory (a smaller config needs less: train.replay_capacity, sac.hidden, "
                         "env.n_per_task, sac.batch_size)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qmp: error: %s\n", one_line(e.what()).c_str());
    return 1;
  }
  return 0;
}
