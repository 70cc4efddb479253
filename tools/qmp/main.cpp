// qmp: batched multi-task RL simulator and learner. One binary, one subcommand per file.
#include <cstdio>
#include <string>

#include "tools/qmp/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qmp: GPU-free batched simulation and learning for multi-task RL (Q-switch Mixture of Policies)"};
  app.name("qmp");
  app.require_subcommand(1);
  app.fallthrough(false);
  // One line, naming what was wrong, then a non-zero exit (CLI11's exit codes).
  app.failure_message([](const CLI::App* failed, const CLI::Error& e) {
    std::string where = failed && failed->get_parent() ? "qmp " + failed->get_name() : "qmp";
    return where + ": error: " + e.what() + " (see '" + where + " --help')\n";
  });

  qmp::cli::add_info_command(app);
  qmp::cli::add_eval_command(app);
  qmp::cli::add_train_command(app);
  qmp::cli::add_report_command(app);

  // CLI11 reports a mistyped command as "a subcommand is required"; name it instead.
  if (argc > 1 && argv[1][0] != '-') {
    std::string known;
    bool found = false;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      found |= sub->get_name() == argv[1];
      known += (known.empty() ? "" : ", ") + sub->get_name();
    }
    if (!found) {
      std::fprintf(stderr, "qmp: error: unknown command '%s' (expected one of: %s; see 'qmp --help')\n", argv[1],
                   known.c_str());
      return 2;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qmp: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
