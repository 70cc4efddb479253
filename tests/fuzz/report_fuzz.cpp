// Fuzz target: the files `qmp report` reads from a run directory (rl/io/report.hpp): a
// config.toml (an input whose first line starts with '#' or '['), a summary.json (one starting
// with '{') or a progress.csv (any other input). A progress.csv that parses goes on into the
// statistics, as two runs of one method, and again over its last task alone (--tasks), so odd
// but accepted curves (one row, huge steps, duplicate columns) reach the bootstrap too.
// Errors are std::runtime_error or std::invalid_argument, on one line.
#include <stdexcept>
#include <string>
#include <vector>

#include "driver/fuzz_driver.hpp"
#include "rl/io/report.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace qmp::rl::io;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const bool is_config = !text.empty() && (text[0] == '#' || text[0] == '[');
  const bool is_summary = !text.empty() && text[0] == '{';
  try {
    RunCurve run;
    if (is_config) {
      parse_run_config(text, "config.toml", run);
      qmp::fuzz::note_outcome("config");
      return 0;
    }
    if (is_summary) {
      parse_run_summary(text, "summary.json", run);
      if (run.builds.empty()) qmp::fuzz::fail("a parsed summary names no build");
      qmp::fuzz::note_outcome("summary");
      return 0;
    }
    parse_progress_csv(text, "progress.csv", run);
    run.env = "point";
    run.method = "qmp";
    run.dir = "a";
    if (run.steps.empty()) return 0;
    std::vector<RunCurve> runs = {run, run};  // the reports point into it: it outlives them
    runs[1].dir = "b";
    runs[1].seed = 1;
    ReportOptions opt;
    opt.bootstrap.reps = 100;
    const std::vector<EnvReport> reports = build_report(runs, opt);
    format_markdown(reports, opt);
    select_tasks(runs, {uint64_t(run.n_task - 1)});
    format_markdown(build_report(runs, opt), opt);
    qmp::fuzz::note_outcome("reported");
  } catch (const std::exception& e) {
    qmp::fuzz::expect_one_line(e.what());
    qmp::fuzz::note_outcome(e.what());
  }
  return 0;
}
