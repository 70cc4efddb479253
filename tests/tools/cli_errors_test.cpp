// The qmp binary's contract for bad input: one line on stderr that names the offending flag or
// value, and a non-zero exit. Runs the built binary as a user would.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace {

struct QmpRun {
  int exit_code;
  std::string out;  // stdout and stderr together
};

QmpRun run_qmp(const std::string& args) {
  const std::string cmd = std::string(QMP_BINARY_DIR) + "/qmp " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  EXPECT_NE(p, nullptr);
  std::string out;
  std::array<char, 4096> buf{};
  while (p && fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int status = p ? pclose(p) : -1;
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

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

TEST(Cli, UnknownSubcommandIsNamed) {
  const QmpRun r = run_qmp("frobnicate");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(count_lines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("frobnicate"), std::string::npos) << r.out;
}

}  // namespace
