// The Manipulation task logic (sim/manipulation/tasks.hpp): reward utilities against values by
// hand, the data file and its errors, the fixed configurations, the observation layout, each
// task's reward and success at constructed states (the success quirks at their boundaries), the
// experts' waypoints, and a kinematic run of each expert to success.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <numbers>
#include <string>

#include "sim/io/text_file.hpp"
#include "sim/manipulation/tasks.hpp"

namespace qmp::sim::manipulation {
namespace {

const std::string kDataFile = std::string(QMP_SOURCE_DIR) + "/sim/data/manipulation/tasks.toml";

const TaskData& data() {
  static const TaskData d = load_task_data(kDataFile);
  return d;
}

constexpr Task kAll[kTasks] = {Task::kDoorOpen, Task::kDoorClose, Task::kDrawerOpen, Task::kDrawerClose};
// Pad centres half apart: the spec's pad gaps (88 and 18 mm) plus the 3 mm pads.
constexpr float kPadHalfOpen = 0.047f, kPadHalfClosed = 0.012f;

// A state from the bodies' placement, the hand and the joints, as our scene would report it.
SceneState make_state(const TaskConfig& cfg, const float hand[3], float angle, float q, bool open = false) {
  SceneState s{};
  std::copy(hand, hand + 3, s.hand);
  s.tcp[0] = hand[0], s.tcp[1] = hand[1], s.tcp[2] = hand[2] - 0.045f;
  const float half = open ? kPadHalfOpen : kPadHalfClosed;
  std::copy(s.tcp, s.tcp + 3, s.pad_r);
  std::copy(s.tcp, s.tcp + 3, s.pad_l);
  s.pad_r[1] -= half;
  s.pad_l[1] += half;
  door_handle_point(data(), cfg.door_pos, angle, s.door_handle);
  door_link_quat(angle, s.door_quat);
  s.door_angle = angle;
  drawer_handle_point(data(), cfg.drawer_pos, q, s.drawer_handle);
  s.drawer_quat[0] = 1;
  s.drawer_q = q;
  return s;
}

TaskConfig config(Task t, int k = 0) { return task_configs(data(), t)[static_cast<size_t>(k)]; }

// The state at reset: hand at its start, joints at their initial values.
SceneState first_state(const TaskConfig& cfg) { return make_state(cfg, cfg.hand0, cfg.door_angle0, cfg.drawer_q0); }

// Bisection for the root of f on [a, b] (f(a), f(b) of opposite signs).
float bisect(const std::function<float(float)>& f, float a, float b) {
  float fa = f(a);
  for (int i = 0; i < 60; ++i) {
    const float m = 0.5f * (a + b), fm = f(m);
    if ((fm < 0) == (fa < 0)) a = m, fa = fm;
    else b = m;
  }
  return 0.5f * (a + b);
}

// ---- reward utilities ----

TEST(ManipulationRewardUtils, ToleranceIsOneInsideAndValueAtMarginAtTheMargin) {
  for (Sigmoid s : {Sigmoid::kGaussian, Sigmoid::kLongTail}) {
    const Tolerance t{0.2f, 0.5f, 0.3f, s};
    EXPECT_EQ(tolerance(0.2f, t, 0.1f), 1.0f);
    EXPECT_EQ(tolerance(0.35f, t, 0.1f), 1.0f);
    EXPECT_EQ(tolerance(0.5f, t, 0.1f), 1.0f);
    EXPECT_NEAR(tolerance(0.8f, t, 0.1f), 0.1f, 1e-6);   // margin above
    EXPECT_NEAR(tolerance(-0.1f, t, 0.1f), 0.1f, 1e-6);  // margin below
    EXPECT_LT(tolerance(1.5f, t, 0.1f), tolerance(0.9f, t, 0.1f));
    EXPECT_EQ(tolerance(0.6f, Tolerance{0.2f, 0.5f, 0.0f, s}, 0.1f), 0.0f);  // no margin: a step
  }
}

TEST(ManipulationRewardUtils, SigmoidsByHand) {
  // long_tail: 1 / ((3 d)^2 + 1) for value_at_1 = 0.1 (scale sqrt(1/0.1 - 1) = 3).
  EXPECT_NEAR(sigmoid(0.5f, 0.1f, Sigmoid::kLongTail), 1.0 / (2.25 + 1.0), 1e-6);
  EXPECT_NEAR(sigmoid(2.0f, 0.1f, Sigmoid::kLongTail), 1.0 / 37.0, 1e-7);
  // gaussian: exp(-0.5 (2.146 d)^2) = 0.1^(d^2).
  EXPECT_NEAR(sigmoid(0.5f, 0.1f, Sigmoid::kGaussian), std::pow(0.1, 0.25), 1e-6);
  EXPECT_NEAR(sigmoid(2.0f, 0.1f, Sigmoid::kGaussian), 1e-4, 1e-9);
  EXPECT_EQ(sigmoid(0.0f, 0.1f, Sigmoid::kGaussian), 1.0f);
  EXPECT_EQ(sigmoid(0.0f, 0.1f, Sigmoid::kLongTail), 1.0f);
}

TEST(ManipulationRewardUtils, HamacherProductIdentities) {
  EXPECT_EQ(hamacher_product(0.0f, 0.0f), 0.0f);
  EXPECT_EQ(hamacher_product(1.0f, 1.0f), 1.0f);
  for (float a : {0.0f, 0.1f, 0.37f, 0.5f, 0.9f, 1.0f}) {
    EXPECT_NEAR(hamacher_product(a, 1.0f), a, 1e-7);  // 1 is the identity
    EXPECT_EQ(hamacher_product(a, 0.0f), 0.0f);       // 0 absorbs
    for (float b : {0.2f, 0.6f})
      EXPECT_EQ(hamacher_product(a, b), hamacher_product(b, a));
  }
  EXPECT_NEAR(hamacher_product(0.5f, 0.5f), 1.0f / 3.0f, 1e-7);
  EXPECT_LE(hamacher_product(0.3f, 0.8f), 0.3f);  // a t-norm: at most the smaller
}

// ---- the data file ----

TEST(ManipulationData, BuiltInFileLoadsWithItsSources) {
  const TaskData& d = data();
  EXPECT_EQ(d.metaworld_commit, "a98086ababc81560772e27e7f63fe5d120c4cc50");
  EXPECT_EQ(d.max_path_length, 500);
  EXPECT_FLOAT_EQ(d.door_open.success_x, 0.08f);
  EXPECT_FLOAT_EQ(d.drawer_close.target_radius, 0.05f);
  EXPECT_FLOAT_EQ(d.layout[static_cast<int>(Task::kDoorClose)].hand_init[0], -0.6f);
  EXPECT_EQ(d.door_close.in_place_sigmoid, Sigmoid::kGaussian);
  EXPECT_EQ(d.drawer_close.in_place_sigmoid, Sigmoid::kLongTail);
  // The data root finds the same file (the build tree links share/qmp/manipulation to it).
  EXPECT_NO_THROW(load_task_data(builtin_task_data_path()));
}

std::string data_text() { return io::read_text_file(kDataFile, io::kMaxConfigBytes, "test"); }

// The error for the built-in text with `from` replaced by `to`.
std::string error_for(const std::string& from, const std::string& to) {
  std::string text = data_text();
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  text.replace(at, from.size(), to);
  try {
    parse_task_data(text, "x.toml");
  } catch (const TaskDataError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for " << to;
  return "";
}

TEST(ManipulationData, ErrorsNameTheFileTheKeyAndWhatWasExpected) {
  std::string e = error_for("success_x = 0.08", "success_x = \"far\"");
  EXPECT_NE(e.find("x.toml:"), std::string::npos) << e;
  EXPECT_NE(e.find("door_open.reward.success_x"), std::string::npos) << e;
  EXPECT_NE(e.find("must be a number"), std::string::npos) << e;

  e = error_for("reach_radius = 0.005", "reach_radius = -1");
  EXPECT_NE(e.find("drawer_close.reward.reach_radius = -1 is out of range (expected a number in [0, 100])"), std::string::npos) << e;

  e = error_for("hand_sigmoid = \"gaussian\"", "hand_sigmoid = \"cosine\"");
  EXPECT_NE(e.find("door_close.reward.hand_sigmoid must be \"gaussian\" or \"long_tail\""), std::string::npos) << e;

  e = error_for("seed = 2003", "sead = 2003");
  EXPECT_NE(e.find("drawer_open.seed is missing"), std::string::npos) << e;

  e = error_for("drawer_q0 = -0.15", "drawer_q0 = -0.15\nextra = 1");
  EXPECT_NE(e.find("unknown key drawer_close.extra"), std::string::npos) << e;

  e = error_for("caging_scale = [3.0, 3.0, 1.0]", "caging_scale = [3.0, 3.0]");
  EXPECT_NE(e.find("drawer_open.reward.caging_scale must be an array of 3 numbers"), std::string::npos) << e;

  EXPECT_THROW(load_task_data("/nonexistent/tasks.toml"), TaskDataError);
}

// ---- configurations ----

TEST(ManipulationConfigs, FiftyPerTaskWithinRangeDeterministicDifferentPerTask) {
  const TaskData& d = data();
  for (Task t : kAll) {
    const TaskLayout& l = d.layout[static_cast<int>(t)];
    const std::vector<TaskConfig> c = task_configs(d, t);
    ASSERT_EQ(c.size(), 50u);
    const std::vector<TaskConfig> again = task_configs(d, t);
    float lo[3] = {1e9f, 1e9f, 1e9f}, hi[3] = {-1e9f, -1e9f, -1e9f};
    for (size_t k = 0; k < c.size(); ++k) {
      EXPECT_EQ(std::memcmp(&c[k], &again[k], sizeof(TaskConfig)), 0) << task_name(t) << " " << k;
      const float* obj = is_door_task(t) ? c[k].door_pos : c[k].drawer_pos;
      const float* other = is_door_task(t) ? c[k].drawer_pos : c[k].door_pos;
      const float* fixed = is_door_task(t) ? d.drawer_pos : d.door_pos;
      for (int i = 0; i < 3; ++i) {
        EXPECT_GE(obj[i], l.object_low[i]);
        EXPECT_LE(obj[i], l.object_high[i]);
        EXPECT_EQ(other[i], fixed[i]);
        EXPECT_FLOAT_EQ(c[k].goal[i], obj[i] + l.goal_offset[i]);
        EXPECT_EQ(c[k].hand0[i], l.hand_init[i]);
        lo[i] = std::min(lo[i], obj[i]);
        hi[i] = std::max(hi[i], obj[i]);
      }
      EXPECT_EQ(c[k].door_angle0, l.door_angle0);
      EXPECT_EQ(c[k].drawer_q0, l.drawer_q0);
    }
    // They spread over the range (50 uniform draws cover most of it).
    for (int i = 0; i < 3; ++i) {
      if (l.object_high[i] > l.object_low[i]) {
        EXPECT_GT(hi[i] - lo[i], 0.8f * (l.object_high[i] - l.object_low[i]));
      }
    }
  }
  // Each task draws from its own seed: door-open's doors are not door-close's.
  EXPECT_NE(config(Task::kDoorOpen, 0).door_pos[0], config(Task::kDoorClose, 0).door_pos[0]);
  EXPECT_NE(config(Task::kDrawerOpen, 0).drawer_pos[0], config(Task::kDrawerClose, 0).drawer_pos[0]);
  EXPECT_FLOAT_EQ(config(Task::kDoorClose).door_angle0, -1.5708f);
  EXPECT_FLOAT_EQ(config(Task::kDrawerClose).drawer_q0, -0.15f);
  // Fewer is a prefix of more.
  EXPECT_EQ(std::memcmp(task_configs(d, Task::kDoorOpen, 3).data(), task_configs(d, Task::kDoorOpen).data(), 3 * sizeof(TaskConfig)), 0);
}

// ---- observation ----

TEST(ManipulationObservation, LayoutObjectOfInterestFirst) {
  for (Task t : kAll) {
    const TaskConfig cfg = config(t, 7);
    const float hand[3] = {0.1f, 0.6f, 0.2f};
    const SceneState s = make_state(cfg, hand, -0.3f, -0.05f, /*open=*/true);
    float obs[kObsDim];
    std::fill(obs, obs + kObsDim, 99.0f);
    observation(data(), t, cfg, s, obs);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(obs[i], hand[i]);
    EXPECT_NEAR(obs[3], 1.0f, 1e-6);  // Meta-World's claws 0.1 apart
    const float* door = is_door_task(t) ? obs + 4 : obs + 11;
    const float* drawer = is_door_task(t) ? obs + 11 : obs + 4;
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(door[i], s.door_handle[i]);
      EXPECT_EQ(drawer[i], s.drawer_handle[i]);
      EXPECT_EQ(obs[18 + i], cfg.goal[i]);
    }
    for (int i = 0; i < 4; ++i) EXPECT_EQ(drawer[3 + i], s.drawer_quat[i]);  // MuJoCo's (w, x, y, z)
    float n = 0;
    for (int i = 0; i < 4; ++i) n += door[3 + i] * door[3 + i];
    EXPECT_NEAR(n, 1.0f, 1e-6);
    for (int i = 21; i < 25; ++i) EXPECT_EQ(obs[i], 0.0f);
  }
  // Closed: the claws 0.03 apart, 0.3.
  const TaskConfig cfg = config(Task::kDoorOpen);
  {
    float obs[kObsDim];
    observation(data(), Task::kDoorOpen, cfg, first_state(cfg), obs);
    EXPECT_NEAR(obs[3], 0.3f, 1e-6);
  }
  // The gripper opening is clipped to [0, 1].
  SceneState s = first_state(cfg);
  s.pad_r[1] = s.pad_l[1] + 0.2f;
  float obs[kObsDim];
  observation(data(), Task::kDoorOpen, cfg, s, obs);
  EXPECT_EQ(obs[3], 1.0f);
}

TEST(ManipulationObservation, DoorQuaternionIsMetaWorldsHandleFrameInScipyOrder) {
  // At the closed door the handle geom's frame is the door_link's geom_quat (w, x, y, z) =
  // (0.151171, 0.690758, -0.150621, 0.690879); scipy writes it (x, y, z, w), z positive (its
  // branch is the largest diagonal entry, m22).
  const TaskConfig cfg = config(Task::kDoorOpen);
  float obs[kObsDim];
  observation(data(), Task::kDoorOpen, cfg, first_state(cfg), obs);
  EXPECT_NEAR(obs[7], 0.690758f, 1e-5);
  EXPECT_NEAR(obs[8], -0.150621f, 1e-5);
  EXPECT_NEAR(obs[9], 0.690879f, 1e-5);
  EXPECT_NEAR(obs[10], 0.151171f, 1e-5);
  // A turn about z by theta turns the handle frame with it: the same rotation, whatever the sign.
  const float theta = -1.2f;
  const SceneState s = make_state(cfg, cfg.hand0, theta, 0.0f);
  observation(data(), Task::kDoorOpen, cfg, s, obs);
  const float* g = data().geometry.door_handle_quat;
  const float c = std::cos(theta / 2), sn = std::sin(theta / 2);
  const float want[4] = {c * g[1] - sn * g[2], c * g[2] + sn * g[1], c * g[3] + sn * g[0], c * g[0] - sn * g[3]};  // x y z w
  const float dot = obs[7] * want[0] + obs[8] * want[1] + obs[9] * want[2] + obs[10] * want[3];
  EXPECT_NEAR(std::abs(dot), 1.0f, 1e-5);
}

TEST(ManipulationObservation, DoorHandleMatchesMuJoCoOnMetaWorldsDoor) {
  // MuJoCo 2.2.2 on Meta-World's door_link (doorlockB.xml: hinge, mesh geom "handle"), door body at
  // (0, 0.9, 0.15), theta = -1: geom_xpos and geom_xmat (row-major) of "handle".
  const float want_pos[3] = {-0.07215f, 0.42595f, 0.15004f};
  const float want_mat[9] = {0.000670f, -0.990119f, 0.140227f, 0.000430f, -0.140226f, -0.990119f, 1.0f, 0.000724f, 0.000332f};
  TaskConfig cfg = config(Task::kDoorOpen);
  cfg.door_pos[0] = 0.0f, cfg.door_pos[1] = 0.9f, cfg.door_pos[2] = 0.15f;
  const SceneState s = make_state(cfg, cfg.hand0, -1.0f, 0.0f);
  float obs[kObsDim];
  observation(data(), Task::kDoorOpen, cfg, s, obs);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(obs[4 + i], want_pos[i], 2e-5) << i;
  const float x = obs[7], y = obs[8], z = obs[9], w = obs[10];
  const float m[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                      2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                      2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)};
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(m[i], want_mat[i], 2e-5) << i;
}

// ---- rewards and success ----

float reward_at(Task t, const TaskConfig& cfg, const SceneState& s, float grab = 1.0f, bool* success = nullptr) {
  const EpisodeInit init = episode_init(data(), t, cfg, first_state(cfg));
  const float a[kActDim] = {0, 0, 0, grab};
  const StepResult r = reward(data(), t, cfg, init, s, a);
  if (success) *success = r.success;
  return r.reward;
}

bool success_at(Task t, const TaskConfig& cfg, const SceneState& s) {
  bool ok = false;
  reward_at(t, cfg, s, 1.0f, &ok);
  return ok;
}

TEST(ManipulationDoorOpen, SuccessWindowOfAnglesFromTheHandleGeometry) {
  for (int k : {0, 17, 49}) {
    const TaskConfig cfg = config(Task::kDoorOpen, k);
    const float far[3] = {0.0f, 0.5f, 0.3f};
    // |handle_x - goal_x| - 0.08 as a function of the angle.
    auto f = [&](float th) {
      float h[3];
      door_handle_point(data(), cfg.door_pos, th, h);
      return std::abs(h[0] - cfg.goal[0]) - 0.08f;
    };
    const float lo = bisect(f, -2.0f, -1.6f), hi = bisect(f, -1.6f, -1.0f);
    // The spec's derived window, about [-1.816, -1.383]: it does not depend on the door's place.
    EXPECT_NEAR(lo, -1.816f, 2e-3);
    EXPECT_NEAR(hi, -1.383f, 2e-3);
    EXPECT_TRUE(success_at(Task::kDoorOpen, cfg, make_state(cfg, far, lo + 1e-3f, 0)));
    EXPECT_TRUE(success_at(Task::kDoorOpen, cfg, make_state(cfg, far, hi - 1e-3f, 0)));
    EXPECT_FALSE(success_at(Task::kDoorOpen, cfg, make_state(cfg, far, lo - 1e-3f, 0)));
    EXPECT_FALSE(success_at(Task::kDoorOpen, cfg, make_state(cfg, far, hi + 1e-3f, 0)));
    EXPECT_FALSE(success_at(Task::kDoorOpen, cfg, make_state(cfg, far, -2.0f, 0)));  // wide open fails
    EXPECT_FALSE(success_at(Task::kDoorOpen, cfg, make_state(cfg, far, 0.0f, 0)));
    EXPECT_EQ(reward_at(Task::kDoorOpen, cfg, make_state(cfg, far, -1.6f, 0), -1.0f), 10.0f);
  }
}

TEST(ManipulationDoorOpen, RewardGrowsWithTheOpeningAndIsSmallFarAway) {
  const TaskConfig cfg = config(Task::kDoorOpen, 3);
  // Far: the hand at the box corner, the door shut, the gripper open (no grab term).
  const float corner[3] = {0.5f, 0.4f, 0.05f};
  const float far_r = reward_at(Task::kDoorOpen, cfg, make_state(cfg, corner, 0.0f, 0), -1.0f);
  EXPECT_GT(far_r, 0.0f);
  EXPECT_LT(far_r, 0.5f);  // only the long tail of the opening term (8 * 0.8 * 0.046)
  // The hand in place at the handle (door point + (0.05, 0.03, -0.01)), the door opening.
  float prev = -1;
  for (float th = 0.0f; th > -1.38f; th -= 0.05f) {
    float h[3];
    door_handle_point(data(), cfg.door_pos, th, h);
    const float hand[3] = {h[0], h[1] + 0.03f, h[2] - 0.01f};
    const float r = reward_at(Task::kDoorOpen, cfg, make_state(cfg, hand, th, 0));
    EXPECT_GT(r, prev) << th;
    prev = r;
  }
  // By hand at theta = -1.2, hand in place, grab = 1: 2 H(1, 1) + 8 (0.2 + 0.8 tol(2.0944 - 1.2)).
  float h[3];
  door_handle_point(data(), cfg.door_pos, -1.2f, h);
  const float hand[3] = {h[0], h[1] + 0.03f, h[2] - 0.01f};
  const double d = (2.0943951 - 1.2 - 0.5) / 1.0471976;
  EXPECT_NEAR(reward_at(Task::kDoorOpen, cfg, make_state(cfg, hand, -1.2f, 0)), 2.0 + 8.0 * (0.2 + 0.8 / (9 * d * d + 1)), 1e-4);
}

TEST(ManipulationDoorClose, SuccessAboveAboutMinus0179) {
  for (int k : {0, 25, 49}) {
    const TaskConfig cfg = config(Task::kDoorClose, k);
    auto dist = [&](float th) {
      float h[3];
      door_handle_point(data(), cfg.door_pos, th, h);
      return std::sqrt((h[0] - cfg.goal[0]) * (h[0] - cfg.goal[0]) + (h[1] - cfg.goal[1]) * (h[1] - cfg.goal[1]) +
                       (h[2] - cfg.goal[2]) * (h[2] - cfg.goal[2]));
    };
    const float edge = bisect([&](float th) { return dist(th) - 0.08f; }, -1.0f, 0.0f);
    EXPECT_NEAR(edge, -0.179f, 2e-3);
    const float far[3] = {-0.5f, 0.4f, 0.4f};
    EXPECT_TRUE(success_at(Task::kDoorClose, cfg, make_state(cfg, far, edge + 1e-3f, 0)));
    EXPECT_FALSE(success_at(Task::kDoorClose, cfg, make_state(cfg, far, edge - 1e-3f, 0)));
    EXPECT_TRUE(success_at(Task::kDoorClose, cfg, make_state(cfg, far, 0.0f, 0)));
    // The reward's own override (10) needs the tighter 5 cm.
    const float r10 = bisect([&](float th) { return dist(th) - 0.05f; }, -1.0f, 0.0f);
    EXPECT_EQ(reward_at(Task::kDoorClose, cfg, make_state(cfg, far, r10 + 1e-3f, 0)), 10.0f);
    EXPECT_LT(reward_at(Task::kDoorClose, cfg, make_state(cfg, far, r10 - 1e-3f, 0)), 10.0f);
  }
}

TEST(ManipulationDoorClose, RewardGrowsAsTheDoorClosesAndIsNearZeroAtTheStart) {
  const TaskConfig cfg = config(Task::kDoorClose, 5);
  EXPECT_LT(reward_at(Task::kDoorClose, cfg, first_state(cfg)), 0.05f);
  float prev = -1;
  for (float th = -1.5708f; th < -0.25f; th += 0.05f) {
    const float r = reward_at(Task::kDoorClose, cfg, make_state(cfg, cfg.hand0, th, 0));
    EXPECT_GT(r, prev) << th;
    prev = r;
  }
  // The tcp at the goal gives the full 3 of hand_in_place.
  const float at_goal[3] = {cfg.goal[0], cfg.goal[1], cfg.goal[2] + 0.045f};
  const float r = reward_at(Task::kDoorClose, cfg, make_state(cfg, at_goal, -1.5708f, 0));
  EXPECT_NEAR(r, 3.0f, 0.05f);
}

TEST(ManipulationDrawerOpen, SuccessAtTheJointLimitNeedsTheEpsilon) {
  const TaskConfig cfg = config(Task::kDrawerOpen, 11);
  const float far[3] = {0.0f, 0.5f, 0.3f};
  // The handle point is 0.19 + q from the goal: success needs q <= -0.16 + epsilon.
  EXPECT_TRUE(success_at(Task::kDrawerOpen, cfg, make_state(cfg, far, 0, -0.16f)));
  EXPECT_TRUE(success_at(Task::kDrawerOpen, cfg, make_state(cfg, far, 0, -0.1595f)));
  EXPECT_FALSE(success_at(Task::kDrawerOpen, cfg, make_state(cfg, far, 0, -0.1585f)));
  EXPECT_FALSE(success_at(Task::kDrawerOpen, cfg, make_state(cfg, far, 0, -0.10f)));
  // Without the epsilon the limit itself sits on the threshold: within float rounding of 0.03.
  float h[3];
  drawer_handle_point(data(), cfg.drawer_pos, -0.16f, h);
  EXPECT_NEAR(std::abs(h[1] - cfg.goal[1]), 0.03f, 1e-6);
}

TEST(ManipulationDrawerOpen, RewardByHandAndMonotoneInTheOpening) {
  const TaskConfig cfg = config(Task::kDrawerOpen, 2);
  // Success state: the hand on the handle point at the limit: 5 (1 + tol(0.03)), tol(0.03) =
  // 1 / (9 (0.01 / 0.2)^2 + 1).
  float h[3];
  drawer_handle_point(data(), cfg.drawer_pos, -0.16f, h);
  EXPECT_NEAR(reward_at(Task::kDrawerOpen, cfg, make_state(cfg, h, 0, -0.16f), -1.0f), 5.0 * (1.0 + 1.0 / 1.0225), 1e-4);
  // Far: the hand in the far corner, the drawer shut: the opening term's tail only, and caging ~0.
  const float corner[3] = {-0.5f, 0.4f, 0.5f};
  const float far_r = reward_at(Task::kDrawerOpen, cfg, make_state(cfg, corner, 0, 0.0f), -1.0f);
  EXPECT_LT(far_r, 1.0f);
  EXPECT_NEAR(far_r, 5.0 * (1.0 / (9 * 0.85 * 0.85 + 1)), 0.15);
  float prev = -1;
  for (float q = 0.0f; q > -0.16f; q -= 0.01f) {
    drawer_handle_point(data(), cfg.drawer_pos, q, h);
    const float r = reward_at(Task::kDrawerOpen, cfg, make_state(cfg, h, 0, q), -1.0f);
    EXPECT_GT(r, prev) << q;
    prev = r;
  }
}

TEST(ManipulationDrawerClose, SuccessFromMinus0055) {
  const TaskConfig cfg = config(Task::kDrawerClose, 40);
  const float far[3] = {0.0f, 0.5f, 0.3f};
  EXPECT_TRUE(success_at(Task::kDrawerClose, cfg, make_state(cfg, far, 0, -0.054f)));
  EXPECT_FALSE(success_at(Task::kDrawerClose, cfg, make_state(cfg, far, 0, -0.056f)));
  EXPECT_TRUE(success_at(Task::kDrawerClose, cfg, make_state(cfg, far, 0, 0.0f)));
  EXPECT_FALSE(success_at(Task::kDrawerClose, cfg, first_state(cfg)));
  EXPECT_EQ(reward_at(Task::kDrawerClose, cfg, make_state(cfg, far, 0, -0.05f), -1.0f), 10.0f);
}

TEST(ManipulationDrawerClose, RewardNearZeroFarAndMonotoneWhilePushing) {
  const TaskConfig cfg = config(Task::kDrawerClose, 9);
  EXPECT_EQ(reward_at(Task::kDrawerClose, cfg, first_state(cfg), -1.0f), 0.0f);  // gripper not closed: no reach
  EXPECT_LT(reward_at(Task::kDrawerClose, cfg, first_state(cfg), 1.0f), 1.0f);  // 10 H(0.1, 0.11): a tenth of the top
  float prev = -1;
  for (float q = -0.15f; q < -0.056f; q += 0.005f) {
    float h[3];
    drawer_handle_point(data(), cfg.drawer_pos, q, h);
    const float hand[3] = {h[0], h[1], h[2] + 0.045f};  // the tcp on the handle point
    const float r = reward_at(Task::kDrawerClose, cfg, make_state(cfg, hand, 0, q));
    EXPECT_GT(r, prev) << q;
    prev = r;
  }
}

TEST(ManipulationEpisodeInit, MarginsAsMetaWorldComputesThem) {
  const TaskData& d = data();
  {
    const TaskConfig cfg = config(Task::kDoorClose);
    const EpisodeInit e = episode_init(d, Task::kDoorClose, cfg, first_state(cfg));
    EXPECT_NEAR(e.in_place_margin, std::sqrt(0.2 * 0.2 + 0.2 * 0.2), 1e-6);  // |goal offset|
    for (int i = 0; i < 3; ++i) EXPECT_EQ(e.hand_init[i], cfg.hand0[i]);
  }
  {
    const TaskConfig cfg = config(Task::kDrawerClose);
    const SceneState s = first_state(cfg);
    const EpisodeInit e = episode_init(d, Task::kDrawerClose, cfg, s);
    EXPECT_NEAR(e.obj_init[2], s.drawer_handle[2] + 0.05f, 1e-7);
    // obj_init = (x, 0.58, 0.14), goal (x, 0.74, 0.09): | sqrt(0.16^2 + 0.05^2) - 0.05 |.
    EXPECT_NEAR(e.in_place_margin, std::sqrt(0.16 * 0.16 + 0.05 * 0.05) - 0.05, 1e-5);
  }
}

// ---- experts: waypoints ----

// An observation with the hand and the object point where we want them.
void obs_with(float obs[kObsDim], const float hand[3], const float obj[3], const float goal[3]) {
  std::fill(obs, obs + kObsDim, 0.0f);
  std::copy(hand, hand + 3, obs);
  std::copy(obj, obj + 3, obs + 4);
  std::copy(goal, goal + 3, obs + 18);
}

void expect_target(Task t, const float hand[3], const float obj[3], const float goal[3], int phase, const float want[3], float p) {
  float obs[kObsDim], target[3], gain, a[kActDim];
  obs_with(obs, hand, obj, goal);
  EXPECT_EQ(expert_target(t, obs, target, &gain), phase) << task_name(t);
  EXPECT_EQ(gain, p) << task_name(t) << " phase " << phase;
  expert_action(t, obs, a);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(target[i], want[i], 1e-6) << task_name(t) << " phase " << phase << " axis " << i;
    EXPECT_NEAR(a[i], p * (want[i] - hand[i]), 1e-4);
  }
  EXPECT_EQ(a[3], t == Task::kDrawerOpen ? -1.0f : 1.0f);
}

TEST(ManipulationExpert, DoorOpenWaypoints) {
  const float obj[3] = {0.1f, 0.7f, 0.15f}, goal[3] = {-0.2f, 0.45f, 0.15f};
  const float door[3] = {0.05f, 0.7f, 0.15f};  // obj - (0.05, 0, 0)
  // Ours: in front of the door point (y below it by more than 3 cm) and low: straight up.
  const float in_front[3] = {0.02f, 0.62f, 0.2f};  // within 0.12 in xy, where the chain would descend
  const float up[3] = {in_front[0], in_front[1], door[2] + 0.2f};
  expect_target(Task::kDoorOpen, in_front, obj, goal, 0, up, 25.0f);
  const float in_front_high[3] = {0.0f, 0.5f, 0.31f};  // high enough: Meta-World's chain from here
  const float w1[3] = {door[0] + 0.06f, door[1] + 0.02f, door[2] + 0.2f};
  expect_target(Task::kDoorOpen, in_front_high, obj, goal, 1, w1, 25.0f);
  const float far_behind[3] = {-0.1f, 0.75f, 0.2f};  // xy 0.158 from the door point, behind it
  expect_target(Task::kDoorOpen, far_behind, obj, goal, 1, w1, 25.0f);
  const float above[3] = {0.1f, 0.72f, 0.35f};  // within 0.12 in xy, 0.2 high
  const float w2[3] = {door[0] + 0.06f, door[1] + 0.02f, door[2]};
  expect_target(Task::kDoorOpen, above, obj, goal, 2, w2, 25.0f);
  // In front and low but on the +x side, as the hand trails the handle in the swing: no rise.
  const float trailing[3] = {0.1f, 0.62f, 0.2f};
  expect_target(Task::kDoorOpen, trailing, obj, goal, 2, w2, 25.0f);
  const float low[3] = {0.1f, 0.72f, 0.17f};
  expect_target(Task::kDoorOpen, low, obj, goal, 3, door, 25.0f);
}

TEST(ManipulationExpert, DoorCloseGoesStraightToTheGoal) {
  const float obj[3] = {-0.3f, 0.8f, 0.15f}, goal[3] = {0.15f, 0.7f, 0.15f};
  const float right[3] = {0.0f, 0.6f, 0.2f}, left[3] = {-0.5f, 0.6f, 0.23f};
  expect_target(Task::kDoorClose, right, obj, goal, 0, goal, 25.0f);
  expect_target(Task::kDoorClose, left, obj, goal, 0, goal, 25.0f);
}

void expect_waypoint(const float hand[3], const float obj[3], const float goal[3], int phase, const float want[3]) {
  float obs[kObsDim], target[3], gain;
  obs_with(obs, hand, obj, goal);
  EXPECT_EQ(door_close_waypoint_target(obs, target, &gain), phase);
  EXPECT_EQ(gain, 25.0f);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(target[i], want[i], 1e-6) << "phase " << phase << " axis " << i;
}

TEST(ManipulationExpert, DoorCloseWaypointVersion) {
  const float obj[3] = {-0.3f, 0.8f, 0.15f}, goal[3] = {0.15f, 0.7f, 0.15f};
  const float door[3] = {-0.25f, 0.92f, 0.25f};  // obj + (0.05, 0.12, 0.1)
  const float right_low[3] = {0.0f, 0.6f, 0.2f};
  const float w0[3] = {0.0f, 0.6f, door[2] + 0.25f};
  expect_waypoint(right_low, obj, goal, 0, w0);
  const float right_high[3] = {0.0f, 0.6f, 0.46f};
  const float w1[3] = {door[0] - 0.02f, door[1], 0.46f};
  expect_waypoint(right_high, obj, goal, 1, w1);
  const float left_low[3] = {-0.5f, 0.6f, 0.2f};
  const float w2[3] = {door[0] - 0.02f, door[1], door[2]};
  expect_waypoint(left_low, obj, goal, 2, w2);
  const float left_level[3] = {-0.5f, 0.6f, 0.23f};
  expect_waypoint(left_level, obj, goal, 3, goal);
}

TEST(ManipulationExpert, DrawerOpenWaypointsAndGains) {
  const float obj[3] = {0.35f, 0.73f, 0.09f}, goal[3] = {0.35f, 0.54f, 0.09f};
  const float drwr[3] = {0.35f, 0.73f, 0.07f};
  const float start[3] = {0.0f, 0.6f, 0.2f};
  const float w0[3] = {drwr[0], drwr[1], drwr[2] + 0.3f};
  expect_target(Task::kDrawerOpen, start, obj, goal, 0, w0, 4.0f);
  const float above[3] = {0.36f, 0.75f, 0.37f};
  expect_target(Task::kDrawerOpen, above, obj, goal, 1, drwr, 4.0f);
  const float low[3] = {0.36f, 0.75f, 0.1f};
  const float w2[3] = {drwr[0], drwr[1] - 0.06f, drwr[2]};
  expect_target(Task::kDrawerOpen, low, obj, goal, 2, w2, 50.0f);
}

TEST(ManipulationExpert, DrawerCloseWaypoints) {
  const float obj[3] = {0.35f, 0.58f, 0.09f}, goal[3] = {0.35f, 0.74f, 0.09f};
  const float drwr[3] = {0.35f, 0.58f, 0.07f};
  const float beyond_low[3] = {0.0f, 0.6f, 0.2f};  // y beyond the handle, below drwr z + 0.23
  const float w0[3] = {0.0f, 0.6f, drwr[2] + 0.5f};
  expect_target(Task::kDrawerClose, beyond_low, obj, goal, 0, w0, 25.0f);
  const float beyond_high[3] = {0.0f, 0.6f, 0.31f};
  const float w1[3] = {drwr[0], drwr[1] - 0.075f, drwr[2] + 0.23f};
  expect_target(Task::kDrawerClose, beyond_high, obj, goal, 1, w1, 25.0f);
  const float front_high[3] = {0.35f, 0.5f, 0.3f};
  const float w2[3] = {drwr[0], drwr[1] - 0.075f, drwr[2]};
  expect_target(Task::kDrawerClose, front_high, obj, goal, 2, w2, 25.0f);
  const float front_low[3] = {0.35f, 0.5f, 0.08f};
  expect_target(Task::kDrawerClose, front_low, obj, goal, 3, drwr, 25.0f);
}

// ---- experts: a kinematic run to success ----
//
// KINEMATIC, NOT PHYSICS. The hand follows the commanded delta exactly (hand += clip(a, -1, 1) *
// 0.01, kept in the hand box), and the door or drawer is moved by a simple rule when the hand is
// engaged with it: the gripper is a point with a few centimetres of extent, the handle a
// few segments, no forces, no inertia, no friction. It proves the experts' phases chain into a
// success in under 500 steps, on every configuration; whether they do so under contact dynamics
// is the env's test.

// The hand relative to the hinge, in the door_link frame (x along the panel, y its normal; the
// handle side is y < 0); rho, alpha its polar form in the world.
struct HingeLocal {
  float x, y, rho, alpha;
};
HingeLocal hinge_local(const TaskConfig& cfg, const float hand[3], float angle) {
  const float* h = data().geometry.door_hinge;
  const float dx = hand[0] - (cfg.door_pos[0] + h[0]), dy = hand[1] - (cfg.door_pos[1] + h[1]);
  const float c = std::cos(angle), s = std::sin(angle);
  return {c * dx + s * dy, -s * dx + c * dy, std::hypot(dx, dy), std::atan2(dy, dx)};
}

// Door-open: the closed gripper in the pocket between the bar (y = -0.12, r 0.019) and the door
// face (y = -0.01) pulls the door open when it presses on the stem (x = 0.325, r 0.013) from the
// free end's side or on the bar from inside. Claw half-width 0.015 along x, the closed fingers
// 0.012 along y.
float door_open_rule(const TaskConfig& cfg, const float hand[3], float angle) {
  const HingeLocal l = hinge_local(cfg, hand, angle);
  const float handle_z = cfg.door_pos[2] + data().geometry.door_handle[2];
  const bool in_pocket = l.y >= -0.13f && l.y <= -0.01f && l.x >= 0.30f && l.x <= 0.46f && std::abs(hand[2] - handle_z) <= 0.05f;
  if (!in_pocket) return angle;
  const float stem_x = 0.325f + 0.013f + 0.015f, bar_y = -0.12f + 0.019f + 0.012f;
  float next = angle;
  if (l.x < stem_x) next = std::min(next, l.alpha + std::acos(stem_x / l.rho));
  if (l.y < bar_y) next = std::min(next, l.alpha - std::asin(bar_y / l.rho));
  return std::max(next, data().geometry.door_angle_range[0]);
}

// Door-close: the gripper (taken as 3 cm across its base) on the handle side of the panel pushes
// the face (y = -0.01) toward closing.
float door_close_rule(const TaskConfig& cfg, const float hand[3], float angle) {
  const HingeLocal l = hinge_local(cfg, hand, angle);
  const bool beside = l.x >= 0.0f && l.x <= 0.45f && l.y >= -0.13f && l.y <= 0.0f && std::abs(hand[2] - cfg.door_pos[2]) <= 0.17f;
  if (!beside) return angle;
  const float face_y = -0.01f - 0.03f;
  if (l.y > face_y) angle = std::max(angle, l.alpha - std::asin(face_y / l.rho));
  return std::min(angle, data().geometry.door_angle_range[1]);
}

float bar_y(const TaskConfig& cfg, float q) {
  const Geometry& g = data().geometry;
  return cfg.drawer_pos[1] + g.drawer_link[1] - 0.15f + q;  // the bar is 1 cm beyond the handle point
}

// Drawer-open: the bar (r 0.009, x +-0.05) between the open fingers (inner faces at +-0.041 in y)
// is dragged by the far finger.
float drawer_open_rule(const TaskConfig& cfg, const float hand[3], float q) {
  const float by = bar_y(cfg, q), bz = cfg.drawer_pos[2] + data().geometry.drawer_link[2];
  const bool caged = std::abs(hand[0] - cfg.drawer_pos[0]) <= 0.05f && std::abs(hand[2] - bz) <= 0.05f && std::abs(hand[1] - by) <= 0.044f;
  if (!caged) return q;
  const float reach = 0.041f - 0.009f;
  if (by > hand[1] + reach) q = std::min(q, q - (by - hand[1] - reach));
  return std::max(q, data().geometry.drawer_q_range[0]);
}

// Drawer-close: the closed fingers (half 0.012 in y) push the bar (r 0.009) or the front.
float drawer_close_rule(const TaskConfig& cfg, const float hand[3], float q) {
  const float by = bar_y(cfg, q), bz = cfg.drawer_pos[2] + data().geometry.drawer_link[2];
  const bool in_front = std::abs(hand[0] - cfg.drawer_pos[0]) <= 0.1f && std::abs(hand[2] - bz) <= 0.06f && hand[1] <= by + 0.01f;
  if (!in_front) return q;
  const float reach = 0.012f + 0.009f;
  if (hand[1] + reach > by) q = std::max(q, q + (hand[1] + reach - by));
  return std::min(q, data().geometry.drawer_q_range[1]);
}

// Steps to the first success (-1: none in the episode). waypoints: door-close's waypoint version.
int kinematic_episode(Task t, const TaskConfig& cfg, bool waypoints = false) {
  const TaskData& d = data();
  float hand[3] = {cfg.hand0[0], cfg.hand0[1], cfg.hand0[2]};
  float angle = cfg.door_angle0, q = cfg.drawer_q0;
  const EpisodeInit init = episode_init(d, t, cfg, make_state(cfg, hand, angle, q));
  for (int step = 0; step < d.max_path_length; ++step) {
    float obs[kObsDim], a[kActDim];
    observation(d, t, cfg, make_state(cfg, hand, angle, q, t == Task::kDrawerOpen), obs);
    expert_action(t, obs, a);
    if (waypoints) {
      float target[3], p;
      door_close_waypoint_target(obs, target, &p);
      for (int i = 0; i < 3; ++i) a[i] = p * (target[i] - obs[i]);
    }
    for (int i = 0; i < 3; ++i)
      hand[i] = std::clamp(hand[i] + std::clamp(a[i], -1.0f, 1.0f) * d.action_scale, d.hand_low[i], d.hand_high[i]);
    switch (t) {
      case Task::kDoorOpen: angle = door_open_rule(cfg, hand, angle); break;
      case Task::kDoorClose: angle = door_close_rule(cfg, hand, angle); break;
      case Task::kDrawerOpen: q = drawer_open_rule(cfg, hand, q); break;
      case Task::kDrawerClose: q = drawer_close_rule(cfg, hand, q); break;
    }
    const StepResult r = reward(d, t, cfg, init, make_state(cfg, hand, angle, q, t == Task::kDrawerOpen), a);
    if (r.success) return step + 1;
  }
  return -1;
}

TEST(ManipulationExpert, KinematicRunReachesSuccessOnEveryConfiguration) {
  for (Task t : kAll) {
    const std::vector<TaskConfig> configs = task_configs(data(), t);
    int worst = 0;
    for (size_t k = 0; k < configs.size(); ++k) {
      const int steps = kinematic_episode(t, configs[k]);
      EXPECT_GT(steps, 0) << task_name(t) << " config " << k << ": no success in 500 kinematic steps";
      worst = std::max(worst, steps);
    }
    std::printf("%s: kinematic expert succeeds within %d steps on all 50 configurations\n", task_name(t), worst);
  }
  // For the record, not a requirement: the spec's door-close waypoints in the same toy.
  int closed = 0;
  for (const TaskConfig& cfg : task_configs(data(), Task::kDoorClose)) closed += kinematic_episode(Task::kDoorClose, cfg, true) > 0;
  std::printf("door-close, waypoint version: %d of 50 configurations succeed kinematically\n", closed);
}

}  // namespace
}  // namespace qmp::sim::manipulation
