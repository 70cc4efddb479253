// The qmp binary's contract for bad input: one line on stderr that names the offending flag or
// value, and a non-zero exit. Runs the built binary as a user would.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/qmp_cli.hpp"
#include "rl/build_info.hpp"
#include "rl/methods/method.hpp"
#include "sim/registry.hpp"

namespace {

struct QmpRun {
  int exit_code;
  std::string out;  // stdout and stderr together
};

QmpRun run_qmp(const std::string& args) {
  const qmp::test::QmpOut o = qmp::test::run_qmp(args);
  return {o.code, o.text};
}

using qmp::test::count_lines;

TEST(Cli, HelpListsSubcommandsAndExitsZero) {
  const QmpRun r = run_qmp("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("info"), std::string::npos);
  EXPECT_NE(r.out.find("eval"), std::string::npos);
}

TEST(Cli, UnknownFlagIsOneLineNamingIt) {
  const QmpRun r = run_qmp("info --no-such-flag");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(count_lines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("--no-such-flag"), std::string::npos) << r.out;
}

TEST(Cli, BadValueIsOneLineNamingTheFlag) {
  const QmpRun r = run_qmp("info --threads lots");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(count_lines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("--threads"), std::string::npos) << r.out;
}

TEST(Cli, MissingSubcommandIsAnError) {
  const QmpRun r = run_qmp("");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(count_lines(r.out), 1) << r.out;
}

TEST(Cli, MissingNestedSubcommandNamesTheChoices) {
  const QmpRun r = run_qmp("model");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(count_lines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("qmp model: error: a subcommand is required (one of: info, check)"), std::string::npos) << r.out;
  const QmpRun info = run_qmp("model info");
  EXPECT_NE(info.out.find("qmp model info: error:"), std::string::npos) << info.out;  // the whole command path
}

TEST(Cli, UnknownSubcommandIsNamed) {
  const QmpRun r = run_qmp("frobnicate");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(count_lines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("frobnicate"), std::string::npos) << r.out;
}

TEST(Cli, UnknownFlagAtAnyLevelIsNamed) {
  // CLI11 would report the missing subcommand or the missing --out first, hiding the typo.
  const std::string out = "/nonexistent/qmp_cli_errors_run";
  struct Case {
    std::string args;
    std::vector<std::string> named;
  } cases[] = {
      {"--no-such-flag", {"unknown flag '--no-such-flag'"}},
      {"--no-such-flag info", {"'--no-such-flag'"}},
      {"-z", {"'-z'"}},
      {"train --bogus", {"unknown flag '--bogus'", "qmp train"}},
      {"train --env point --method qmp --out " + out + " --bogus --also=3", {"'--bogus'", "'--also=3'"}},
      {"train --env point --method qmp --out " + out + " stray", {"unexpected argument 'stray'"}},
      {"eval --env maze --nope", {"'--nope'", "qmp eval"}},
      {"eval --nope", {"'--nope'"}},
      {"sweep --nope", {"'--nope'"}},
      {"report --nope", {"'--nope'"}},
      {"info --seconds 0 --nope", {"'--nope'"}},
  };
  for (const Case& c : cases) {
    const QmpRun r = run_qmp(c.args);
    EXPECT_NE(r.exit_code, 0) << c.args;
    EXPECT_EQ(count_lines(r.out), 1) << c.args << "\n" << r.out;
    for (const std::string& n : c.named) EXPECT_NE(r.out.find(n), std::string::npos) << c.args << "\n" << r.out;
  }
}

TEST(Cli, TrainHelpListsTheRegisteredEnvsAndMethods) {
  const QmpRun r = run_qmp("train --help");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  for (const qmp::sim::EnvFamily& f : qmp::sim::env_families()) {
    EXPECT_NE(r.out.find(f.name), std::string::npos) << f.name << "\n" << r.out;
    EXPECT_NE(r.out.find(f.description), std::string::npos) << f.name << "\n" << r.out;
  }
  for (const qmp::rl::MethodSpec& m : qmp::rl::methods()) EXPECT_NE(r.out.find(m.name), std::string::npos) << m.name;
}

TEST(Cli, UnknownEnvOrMethodListsTheRegistries) {
  const std::string out = " --out /nonexistent/qmp_cli_errors_run";
  for (const std::string& args : std::vector<std::string>{"train --env mars --method qmp" + out, "eval --env mars",
                                  "train --env point --method qmpx" + out, "train --method qmp" + out,
                                  "train --env point" + out}) {
    const QmpRun r = run_qmp(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_EQ(count_lines(r.out), 1) << args << "\n" << r.out;
    const bool about_env = args.find("mars") != std::string::npos || args.find("--env") == std::string::npos;
    if (about_env) {
      for (const std::string& n : qmp::sim::env_family_names()) EXPECT_NE(r.out.find(n), std::string::npos) << args << "\n" << r.out;
    } else {
      for (const std::string& n : qmp::rl::method_names()) EXPECT_NE(r.out.find(n), std::string::npos) << args << "\n" << r.out;
    }
  }
}

TEST(Cli, VersionIsPrinted) {
  const QmpRun r = run_qmp("--version");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(r.out.rfind("qmp ", 0), 0u) << r.out;
  // The build's commit, as summary.json and sweep.json record it (tools/cmake/build_commit.cmake).
  EXPECT_NE(r.out.find("(commit " + std::string(qmp::rl::build_commit()) + ")"), std::string::npos) << r.out;
}

}  // namespace
