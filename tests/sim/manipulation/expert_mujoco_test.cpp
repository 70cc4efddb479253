// The scripted experts in MuJoCo 2.2 and in our engine, on the same scene file and the same 50
// configurations of each task. The contact solvers differ, so the outcomes are compared: the
// per-task success rates agree within 0.1, both reach 0.9, and the object's final joint value
// agrees on average within the stated tolerances.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "sim/manipulation/expert_mujoco.hpp"

namespace qmp::sim::manipulation {
namespace {

// Measured on 2026-12-25 (printed below), with the door's and the drawer's limits MuJoCo's soft
// limit (sim/articulated/contact.hpp): mean |ours - MuJoCo| of the final joint over the 50
// configurations was 0.20 rad for door-open, 0.032 rad for door-close, 0.5 mm for drawer-open and
// 0.3 mm for drawer-close. Drawer: both engines' expert holds the drawer 17 mm past its open stop
// (-0.177 ours, -0.176 MuJoCo) and pushes it 34 mm past its closed one; with the inelastic stop
// we had before, ours sat on the stops and the drawer-open gap was 2 cm (docs/RESULTS.md,
// 2026-12-25). Door-close: at the end the expert's hand is jammed on the handle with about 1 kN of
// servo force (MuJoCo: the x servo's target 0.46 m away, contacts of 100-280 N); ours ends 0.03
// rad past the closed stop (the jam's 200 N m through the soft limit), MuJoCo's within 0.006 of it:
// where a jam settles is the contact solvers' difference (the inelastic stop hid it: 0.002).
// Door-open: MuJoCo on this scene holds every door at its -2 rad stop (mean -2.01); ours stops at
// a median -1.83, and in 2 of 50 the hand slips off the bar after success and the door creeps back
// (to -0.26 at worst). Meta-World's own scene in MuJoCo 2.2 stops at -1.77 (-1.83 to -1.70;
// tools/metaworld_door_open.cpp), nearer ours than MuJoCo on ours. The bounds leave room over
// the measured values (1.5x, and 4x for the drawer's sub-millimetre ones).
constexpr double kDoorOpenAngleTolerance = 0.35;  // rad
constexpr double kDoorCloseAngleTolerance = 0.05;  // rad
constexpr double kDrawerTolerance = 0.002;         // m

TEST(ManipulationMujoco, ExpertOutcomesAgree) {
  const ManipulationConfig cfg;
  constexpr int kEpisodes = 50;
  const ExpertOutcomes mj = run_expert_mujoco(cfg, kEpisodes);
  const ExpertOutcomes ours = run_expert_ours(cfg, kEpisodes, 2);
  const char* names[kTasks] = {"door-open", "door-close", "drawer-open", "drawer-close"};
  for (int t = 0; t < kTasks; ++t) {
    double diff = 0;
    for (int e = 0; e < kEpisodes; ++e) diff += std::abs(double(ours[t].final_joint[e]) - mj[t].final_joint[e]);
    diff /= kEpisodes;
    if (std::getenv("QMP_PRINT_FINALS"))
      for (int e = 0; e < kEpisodes; ++e) std::printf("  %s ep %d ours %.3f mujoco %.3f\n", names[t], e, ours[t].final_joint[e], mj[t].final_joint[e]);
    std::printf("%-12s success ours %.2f MuJoCo %.2f; final joint mean |diff| %.4f\n", names[t], ours[t].success_rate(),
                mj[t].success_rate(), diff);
    EXPECT_NEAR(ours[t].success_rate(), mj[t].success_rate(), 0.1) << names[t];
    EXPECT_GE(ours[t].success_rate(), 0.9) << names[t] << " (ours)";
    EXPECT_GE(mj[t].success_rate(), 0.9) << names[t] << " (MuJoCo)";
    EXPECT_LE(diff, t == 0 ? kDoorOpenAngleTolerance : t == 1 ? kDoorCloseAngleTolerance : kDrawerTolerance) << names[t];
  }
}

}  // namespace
}  // namespace qmp::sim::manipulation
