// `qmp report DIR...`: final success per method over the seeds found below the given
// directories, with a 95% t-interval (rl/io/report.hpp). Unfinished runs count with their
// last evaluation and are flagged.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "rl/io/report.hpp"
#include "tools/qmp/commands.hpp"

namespace qmp::cli {

void add_report_command(CLI::App& app) {
  struct Opts {
    std::vector<std::string> dirs;
    bool markdown = false;
    long long at_steps = 0;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* c = app.add_subcommand("report", "table of final success per method (mean, 95% interval over seeds)");
  c->add_option("dirs", o->dirs, "run directories or directories holding runs")->required();
  c->add_flag("--markdown", o->markdown, "print a markdown table");
  c->add_option("--at-steps", o->at_steps, "use each run's evaluation at N env steps instead of its final one")
      ->check(CLI::PositiveNumber);
  c->callback([o] {
    const auto runs = rl::io::find_runs(o->dirs, o->at_steps);
    std::fputs(rl::io::format_table(rl::io::summarize(runs), o->markdown).c_str(), stdout);
  });
}

}  // namespace qmp::cli
