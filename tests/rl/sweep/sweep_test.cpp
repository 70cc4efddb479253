// Sweep specs: what they expand into, the cells' stable ids, and named errors.
#include "rl/sweep/sweep.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>

#include "common/run_files.hpp"

namespace qmp::rl::sweep {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

const char* kSpec = R"(
envs = ["point"]
methods = ["qmp", "separated"]
seeds = "3-4"
env_steps = 1200
[set]
"sac.hidden" = [16, 16]
"eval.interval" = 400
[grid]
"sac.lr" = [3e-4, 1e-3]
"sac.batch_size" = [16, 32]
)";

TEST(SweepSpec, ParsesEveryKey) {
  const SweepSpec s = parse_sweep_spec(kSpec, "spec.toml");
  EXPECT_THAT(s.envs, ElementsAre("point"));
  EXPECT_THAT(s.methods, ElementsAre("qmp", "separated"));
  EXPECT_THAT(s.seeds, ElementsAre(3, 4));
  EXPECT_EQ(s.env_steps, 1200);
  EXPECT_THAT(s.sets, ElementsAre("eval.interval=400", "sac.hidden=[16,16]"));  // key order
  ASSERT_EQ(s.grid.size(), 2u);
  EXPECT_EQ(s.grid[0].first, "sac.batch_size");
  EXPECT_EQ(s.grid[1].first, "sac.lr");
  EXPECT_THAT(s.grid[1].second, ElementsAre("0.0003", "0.001"));  // shortest exact form
}

TEST(SweepSpec, ExpandsEnvMethodPointSeedInOrder) {
  const std::vector<Cell> cells = expand(parse_sweep_spec(kSpec, "spec.toml"));
  ASSERT_EQ(cells.size(), 1u * 2 * 4 * 2);
  EXPECT_EQ(cells[0].dir, "point/qmp/sac.batch_size=16,sac.lr=0.0003/seed3");
  EXPECT_EQ(cells[1].dir, "point/qmp/sac.batch_size=16,sac.lr=0.0003/seed4");
  EXPECT_EQ(cells[2].dir, "point/qmp/sac.batch_size=16,sac.lr=0.001/seed3");
  EXPECT_EQ(cells[15].dir, "point/separated/sac.batch_size=32,sac.lr=0.001/seed4");
  EXPECT_THAT(cells[2].sets, ElementsAre("eval.interval=400", "sac.hidden=[16,16]", "sac.batch_size=16", "sac.lr=0.001"));
  std::set<std::string> ids;
  for (const Cell& c : cells) ids.insert(c.id);
  EXPECT_EQ(ids.size(), cells.size()) << "every cell computes something different";
}

// Cells start seed by seed: all 8 (method, point) cells of the first seed, then those of the
// second, each seed's in expand's order; a spec's seed list order is kept ("4,3" starts with 4).
TEST(SweepSpec, CellsStartSeedBySeed) {
  const std::vector<Cell> cells = expand(parse_sweep_spec(kSpec, "spec.toml"));
  const std::vector<size_t> order = start_order(cells);
  ASSERT_EQ(order.size(), cells.size());
  EXPECT_EQ(std::set<size_t>(order.begin(), order.end()).size(), cells.size());
  for (size_t i = 0; i < order.size(); ++i) {
    EXPECT_EQ(cells[order[i]].seed, i < 8 ? 3u : 4u) << i;
    if (i % 8 > 0) {
      EXPECT_LT(order[i - 1], order[i]) << i;  // expand's order within a seed
    }
  }
  EXPECT_EQ(cells[order[1]].dir, "point/qmp/sac.batch_size=16,sac.lr=0.001/seed3");
  EXPECT_EQ(cells[order[4]].dir, "point/separated/sac.batch_size=16,sac.lr=0.0003/seed3");
  std::string reversed = kSpec;
  reversed.replace(reversed.find("seeds = "), std::string("seeds = \"3-4\"").size(), "seeds = \"4,3\"");
  const std::vector<Cell> r = expand(parse_sweep_spec(reversed, "spec.toml"));
  EXPECT_EQ(r[start_order(r)[0]].seed, 4u);
}

TEST(SweepSpec, IdsIgnoreTheBudgetButNotTheConfig) {
  std::string longer = kSpec;
  longer.replace(longer.find("1200"), 4, "9600");
  const std::vector<Cell> a = expand(parse_sweep_spec(kSpec, "a")), b = expand(parse_sweep_spec(longer, "b"));
  for (size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].id, b[k].id) << a[k].dir;
  std::string other = kSpec;
  other.replace(other.find("400"), 3, "200");
  EXPECT_NE(expand(parse_sweep_spec(other, "c"))[0].id, a[0].id);
}

std::string error_of(const std::string& text) {
  try {
    expand(parse_sweep_spec(text, "spec.toml"));
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(SweepSpec, SeedListsAreRangesAndCommaLists) {
  EXPECT_EQ(parse_seed_list("3"), (std::vector<uint64_t>{3}));
  EXPECT_EQ(parse_seed_list("0-2"), (std::vector<uint64_t>{0, 1, 2}));
  EXPECT_EQ(parse_seed_list("5,0-1,9"), (std::vector<uint64_t>{5, 0, 1, 9}));
  EXPECT_EQ(parse_seed_list("9223372036854775807"), (std::vector<uint64_t>{9223372036854775807ull}));
  for (const char* bad : {"", "-", "1-", "-1", "3-1", "1-2-3", "1,,2", "1,", "a", "9223372036854775808", "0-100000",
                          "0-99999,100000"})
    EXPECT_THROW(parse_seed_list(bad), std::invalid_argument) << bad;
  EXPECT_EQ(parse_seed_list("0-99999").size(), 100000u);
  try {
    parse_seed_list("1,2,1");
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("seed 1 is given twice"));
  }
}

TEST(SweepSpec, BadSpecsAreNamedErrors) {
  const std::string base = "envs = [\"point\"]\nmethods = [\"qmp\"]\nseeds = [0]\nenv_steps = 100\n";
  EXPECT_THAT(error_of(base + "colour = 1\n"), HasSubstr("spec.toml: colour: unknown key"));
  EXPECT_THAT(error_of("methods = [\"qmp\"]\nseeds = [0]\nenv_steps = 1\n"), HasSubstr("spec.toml: envs: expected"));
  EXPECT_THAT(error_of("envs = [\"point\"]\nmethods = [\"qmp\"]\nseeds = \"4-1\"\nenv_steps = 1\n"),
              HasSubstr("spec.toml: seeds: expected A-B (A <= B)"));
  EXPECT_THAT(error_of("envs = [\"point\"]\nmethods = [\"qmp\"]\nseeds = [-1]\nenv_steps = 1\n"), HasSubstr("seeds"));
  EXPECT_THAT(error_of("envs = [\"point\"]\nmethods = [\"qmp\"]\nseeds = [0]\nenv_steps = 0\n"), HasSubstr("env_steps"));
  EXPECT_THAT(error_of(base + "[grid]\n\"sac.lr\" = []\n"), HasSubstr("grid.sac.lr: expected a non-empty array"));
  EXPECT_THAT(error_of(base + "[set]\nsac.lr = 1\n"), HasSubstr("set.sac: expected a value; write dotted keys quoted"));
  EXPECT_THAT(error_of(base + "[set]\n\"sac.lrr\" = 1\n"), HasSubstr("cell point/qmp seed 0: --set: sac.lrr"));
  EXPECT_THAT(error_of("envs = [\"mars\"]\nmethods = [\"qmp\"]\nseeds = [0]\nenv_steps = 1\n"), HasSubstr("mars"));
  EXPECT_THAT(error_of(base + "env_steps = 2\n"), HasSubstr("spec.toml:5"));  // TOML's own error, with its line
}

// A cell's config.toml against the spec: the budget, the threads, the backend and (when the spec
// leaves it to the machine) the resolved precision may differ; any other field is named.
TEST(CellConfig, OnlyWhatASweepMayChangeIsIgnored) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("qmp_cell_config_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const Cell cell = expand(parse_sweep_spec(kSpec, "spec.toml"))[0];
  EXPECT_TRUE(cell_config_difference(cell, dir.string()).key.empty()) << "no run there yet";
  fs::create_directories(dir);
  TrainConfig ran = cell.config;
  ran.train.env_steps *= 4;
  ran.train.threads = 2;
  ran.sac.backend = "fp32";
  ran.sac.precision = "fp32";  // what "auto" resolved to
  std::ofstream(dir / "config.toml") << ran.to_toml();
  EXPECT_TRUE(cell_config_difference(cell, dir.string()).key.empty()) << cell_config_difference(cell, dir.string()).key;
  Cell pinned = cell;
  pinned.config.sac.precision = "bf16";
  EXPECT_EQ(cell_config_difference(pinned, dir.string()).key, "sac.precision");
  ran.eval.interval = 200;
  std::ofstream(dir / "config.toml") << ran.to_toml();
  const ConfigDifference d = cell_config_difference(cell, dir.string());
  EXPECT_EQ(d.key, "eval.interval");
  EXPECT_EQ(d.first, "200");
  EXPECT_EQ(d.second, "400");
  // A run from before sac.log_std_clamp existed trained with the hard clamp, not today's default,
  // so it is not the cell's run.
  ran.eval.interval = cell.config.eval.interval;
  const std::string old = test::config_without_log_std_clamp(ran.to_toml());
  ASSERT_EQ(old.find("log_std_clamp"), std::string::npos);
  std::ofstream(dir / "config.toml") << old;
  const ConfigDifference legacy = cell_config_difference(cell, dir.string());
  EXPECT_EQ(legacy.key, "sac.log_std_clamp");
  EXPECT_EQ(legacy.first, "\"hard\"");
  fs::remove_all(dir);
}

// A cell's state from its run directory. An interrupted run counts the env steps of its last
// evaluation, so that a resumed sweep's rate and ETA start from them (they once started at 0,
// and the first minutes of a resumed sweep said "ETA 20s").
TEST(CellStatus, AnInterruptedRunCountsItsLastEvaluation) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("qmp_cell_status_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  EXPECT_EQ(cell_status(dir.string(), 300).state, CellState::kPending);
  fs::create_directories(dir);
  std::ofstream(dir / "config.toml") << "[train]\nmethod = \"qmp\"\n";
  EXPECT_EQ(cell_status(dir.string(), 300).env_steps, 0);  // no evaluation yet
  std::ofstream(dir / "progress.csv") << "env_steps,success_mean\n100,0\n200,0.5\n";
  CellStatus st = cell_status(dir.string(), 300);
  EXPECT_EQ(st.state, CellState::kInterrupted);
  EXPECT_EQ(st.env_steps, 200);
  EXPECT_FALSE(st.finished);
  EXPECT_EQ(last_evaluation_steps(dir.string()), 200);
  {  // longer than the tail it reads: the last row still
    std::ofstream csv(dir / "progress.csv");
    csv << "env_steps,success_mean\n";
    for (int r = 1; r <= 5000; ++r) csv << r * 100 << ",0.25\n";
  }
  EXPECT_EQ(last_evaluation_steps(dir.string()), 500000);
  std::ofstream(dir / "progress.csv") << "env_steps,success_mean\n";
  EXPECT_EQ(last_evaluation_steps(dir.string()), 0);
  std::ofstream(dir / "progress.csv") << "env_steps,success_mean\n100,0\n200,0.5\n";
  std::ofstream(dir / "summary.json") << "{\"env_steps\": 300}\n";
  st = cell_status(dir.string(), 300);
  EXPECT_EQ(st.state, CellState::kDone);
  EXPECT_EQ(st.env_steps, 300);
  st = cell_status(dir.string(), 600);  // its budget grew: to resume, from where it finished
  EXPECT_EQ(st.state, CellState::kInterrupted);
  EXPECT_EQ(st.env_steps, 300);
  fs::remove_all(dir);
}

// The sweep's rate counts the steps its cells compute: a resumed cell that falls back from its
// last evaluation to its checkpoint subtracts nothing, and the steps it computes again count.
TEST(StepsComputed, CountsAdvancesAndNotFallsBack) {
  StepsComputed c({5000, 0, 12000});  // an interrupted cell, a new one, a finished one
  EXPECT_EQ(c.total(), 0);
  c.observe(0, 4000);  // resumed from its checkpoint at 4000
  c.observe(1, 1000);
  c.observe(2, 12000);
  EXPECT_EQ(c.total(), 1000);
  c.observe(0, 6000);  // 4000 -> 6000 computed, 1000 of it again
  EXPECT_EQ(c.total(), 3000);
  c.observe(1, 1000);
  EXPECT_EQ(c.total(), 3000);
  EXPECT_THROW(c.observe(3, 1), std::out_of_range);
}

}  // namespace
}  // namespace qmp::rl::sweep
