// qmp: batched multi-task RL simulator and learner. One binary, one subcommand per file.
#include <cstdio>
#include <new>
#include <string>
#include <string_view>
#include <vector>

#include "rl/build_info.hpp"
#include "rl/io/run_lock.hpp"
#include "sim/io/text_file.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/interrupt.hpp"

// An error is one line: control characters echoed from the input (a newline in a --set value,
// a layout, a path) are shown escaped, so logs and scripts see one line per error.
using qmp::sim::io::one_line;

namespace {

// The command an error belongs to (qmp, or qmp train, ...): the outermost one given an argument
// it does not take, else the innermost one given on the line.
const CLI::App* culprit(const CLI::App* app) {
  if (!app->remaining().empty()) return app;
  const std::vector<CLI::App*> subs = app->get_subcommands();
  return subs.empty() ? app : culprit(subs.front());
}

// The arguments no command took, at every level: "unknown flag '--x'", "unexpected argument 'y'".
std::string unknown_arguments(const std::vector<std::string>& extra) {
  std::string flags, others;
  int n_flags = 0, n_others = 0;
  for (const std::string& a : extra) {
    const bool flag = a.size() > 1 && a[0] == '-';
    std::string& list = flag ? flags : others;
    list += (list.empty() ? "'" : ", '") + one_line(a) + "'";
    ++(flag ? n_flags : n_others);
  }
  std::string s;
  if (n_flags) s = (n_flags > 1 ? "unknown flags " : "unknown flag ") + flags;
  if (n_others) s += (s.empty() ? "" : "; ") + std::string(n_others > 1 ? "unexpected arguments " : "unexpected argument ") + others;
  return s;
}

std::string g_command_line;

// An argument as a POSIX shell reads it back: bare when it holds only safe characters, else in
// single quotes (a quote inside as '\'').
std::string shell_quoted(std::string_view a) {
  const bool safe = !a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                                                      "_-.,/:=+@%") == std::string_view::npos;
  if (safe) return std::string(a);
  std::string q = "'";
  for (const char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

namespace qmp::cli {
void set_command_line(int argc, char** argv) {
  g_command_line = "qmp";
  for (int i = 1; i < argc; ++i) g_command_line += " " + shell_quoted(argv[i]);
}
const std::string& command_line() { return g_command_line; }
}  // namespace qmp::cli

int main(int argc, char** argv) {
  qmp::cli::set_command_line(argc, argv);
  CLI::App app{"qmp: GPU-free batched simulation and learning for multi-task RL (Q-switch Mixture of Policies)"};
  app.name("qmp");
  app.require_subcommand(1);
  app.fallthrough(false);
  // One line, naming what was wrong, then a non-zero exit (CLI11's exit codes).
  // CLI11 checks that a subcommand or a required option is there before it looks at arguments
  // nobody took, so `qmp --no-such-flag` would say "A subcommand is required" and `qmp train
  // --bogus` "--out is required": an unknown argument at any level is named first.
  app.failure_message([](const CLI::App* failed, const CLI::Error& e) {
    const CLI::App* given = failed ? culprit(failed) : nullptr;
    std::string where;  // the command path, e.g. "qmp model info"
    for (const CLI::App* a = given; a && a->get_parent(); a = a->get_parent()) where = " " + a->get_name() + where;
    where = "qmp" + where;
    const std::vector<std::string> extra = failed ? failed->remaining(/*recurse=*/true) : std::vector<std::string>{};
    std::string what = extra.empty() ? one_line(e.what()) : unknown_arguments(extra);
    // "A subcommand is required": say which (`qmp model` -> info, check).
    const CLI::App* level = given ? given : failed;
    if (extra.empty() && level && std::string_view(e.what()).find("subcommand is required") != std::string_view::npos) {
      std::string names;
      for (const CLI::App* sub : level->get_subcommands([](const CLI::App*) { return true; }))
        names += (names.empty() ? "" : ", ") + sub->get_name();
      if (!names.empty()) what = "a subcommand is required (one of: " + names + ")";
    }
    return where + ": error: " + what + " (see '" + where + " --help')\n";
  });
  app.set_version_flag("--version", std::string("qmp " QMP_VERSION_STRING " (commit ") + qmp::rl::build_commit() + ")");

  qmp::cli::add_info_command(app);
  qmp::cli::add_eval_command(app);
  qmp::cli::add_train_command(app);
  qmp::cli::add_report_command(app);
  qmp::cli::add_sweep_command(app);
  qmp::cli::add_bench_command(app);
  qmp::cli::add_profile_command(app);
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
  } catch (const qmp::cli::Interrupted& e) {  // stopped on SIGINT/SIGTERM, resumable: not an error
    std::fprintf(stderr, "qmp %s\n", one_line(e.what()).c_str());
    return qmp::cli::interrupted_exit_code();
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
