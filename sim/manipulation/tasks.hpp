// Manipulation (4 tasks: door-open, door-close, drawer-open, drawer-close on one table): the task
// logic of Meta-World v2 as pure functions of what the physics reports, so that our engine's env
// and a MuJoCo harness share one definition. No physics here, no state: every function reads the
// constants (TaskData, from sim/data/manipulation/tasks.toml), a task's fixed configuration and
// a SceneState, and returns numbers.
//
// Per episode:  cfg = task_configs(data, task)[k]          (the env places bodies and joints)
//               init = episode_init(data, task, cfg, first) (after the hand has settled at reset)
// Per step:     observation(...), reward(...)               (on the state after the step)
// Evaluation success (success at any step of the episode) is the env's business.
//
// The facts are in shared/spec/ENVIRONMENTS.md, section 3; each constant's source line in
// Meta-World (commit in the data file) is next to it in tasks.toml.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace qmp::sim::manipulation {

enum class Task : int { kDoorOpen = 0, kDoorClose = 1, kDrawerOpen = 2, kDrawerClose = 3 };
inline constexpr int kTasks = 4, kObsDim = 25, kActDim = 4;

// "door-open", "door-close", "drawer-open", "drawer-close" (Meta-World's names without -v2).
const char* task_name(Task task);
inline bool is_door_task(Task task) { return task == Task::kDoorOpen || task == Task::kDoorClose; }

// What the physics gives, per instance per step, world frame, metres/radians.
// The two handle points are Meta-World's task points, not a collision geom's centre; compute
// them with door_handle_point() / drawer_handle_point() below (or put the sites there):
//   door:   in the door_link (hinge) frame (0.3757, -0.1071, 0): Meta-World's mesh geom "handle",
//           whose frame MuJoCo moves to the mesh's inertial frame; the bars' centres are at y = -0.12.
//   drawer: drawer_link origin + (0, -0.16, 0), 1 cm in front of the bar's centre line.
// A point elsewhere moves the success windows (a handle at the bar's centre (0.381, -0.12)
// makes door-open's [-1.776, -1.354] instead of [-1.816, -1.383]; a drawer point at the bar
// leaves drawer-open unreachable, its error then 0.20 + q against 0.03).
// Where our scene differs from Meta-World: its hand is a mocap-welded body whose *target* moves
// by clip(a, -1, 1) * 0.01 and is clipped to the hand box; ours is on slide joints tracking such
// a target. hand is the hand's position, not the target's, in both. The hand starts at hand0
// unclipped (door-close's x = -0.6 is outside the box; the first step's target is clipped).
struct SceneState {
  float hand[3];                 // site "hand" (Meta-World: body "hand", obs[0:3])
  float tcp[3];                  // tool centre point: between the pads, 4.5 cm below the hand
  float pad_r[3], pad_l[3];      // the finger pads' centres (Meta-World's bodies rightpad / leftpad)
  float door_handle[3]; float door_quat[4];    // door handle point; the door link's orientation (w,x,y,z)
  float door_angle;              // hinge "door_hinge", range [-2, 0]
  float drawer_handle[3]; float drawer_quat[4];  // drawer handle point; the drawer link's orientation (w,x,y,z)
  float drawer_q;                // slide "drawer_slide", range [-0.16, 0]
};

// One of the 50 fixed configurations of a task: where the door and drawer top-level bodies are
// placed, the initial joint values, the hand start, the goal.
struct TaskConfig {
  float door_pos[3]; float drawer_pos[3];
  float door_angle0; float drawer_q0;
  float hand0[3];                // Meta-World's hand_init_pos (door-close's lies outside the hand box)
  float goal[3];                 // Meta-World's _target_pos, also obs[18:21]
};

// reward_utils.tolerance's sigmoids (the two the four tasks use).
enum class Sigmoid : int { kGaussian = 0, kLongTail = 1 };

// reward_utils.tolerance(x, bounds=(lo, hi), margin, sigmoid). For terms whose margin Meta-World
// computes at reset or per step, `margin` is unused (0 in the data file) and the code says how.
struct Tolerance {
  float lo = 0, hi = 0, margin = 0;
  Sigmoid sigmoid = Sigmoid::kLongTail;
};

// Where Meta-World's task points sit on the objects, and the joints' ranges.
struct Geometry {
  float door_hinge[3];           // door_link origin in the door body frame
  float door_handle[3];          // Meta-World's handle point (geom "handle") in the door_link frame
  float door_handle_quat[4];     // that geom's orientation in the door_link frame (w, x, y, z)
  float door_angle_range[2];
  float drawer_link[3];          // drawer_link origin in the drawer body frame at q = 0 (slides along +y)
  float drawer_handle[3];        // Meta-World's drawer point in the drawer_link frame
  float drawer_q_range[2];
};

// Per task: where its object may be, where the rest of the scene is, the hand start, the goal.
struct TaskLayout {
  uint64_t seed = 0;             // the 50 configurations are drawn once from this
  float object_low[3], object_high[3];  // the task's object body: door body (door tasks), drawer body
  float goal_offset[3];          // goal = the object body's position + goal_offset
  float hand_init[3];
  float door_angle0 = 0, drawer_q0 = 0;
};

struct DoorOpenReward {
  float handle_offset[3];        // Meta-World's "door" point = handle + this
  float floor_radius;            // inside this xy radius the funnel's floor is 0
  float floor_log_scale, floor_log_offset;  // floor = scale * log(radius - floor_radius) + offset
  Tolerance above_floor;         // margin = floor * above_floor_margin_per_floor
  float above_floor_margin_per_floor;
  float in_place_offset[3];      // the hand's place: door point + this
  Tolerance in_place;
  float tried_angle, tried_weight;  // tried_weight * [theta < tried_angle]
  float opened_angle;            // x = opened_angle + theta
  Tolerance opened;
  float opened_weight;
  float ready_grab_weight, open_weight;  // reward = w1 hamacher(ready, grab) + w2 opened
  float success_x;               // |handle_x - goal_x| <= success_x
  float success_reward;
};

struct DoorCloseReward {
  float target_radius;           // in_place bounds (0, r); reward overridden when distance < r
  Sigmoid in_place_sigmoid;      // margin = |obj_init - goal| (EpisodeInit)
  float hand_bounds_fraction;    // hand_in_place bounds (0, fraction * r)
  float hand_margin_extra;       // margin = |hand_init - handle| + extra (per step)
  Sigmoid hand_sigmoid;
  float hand_weight, in_place_weight;
  float success_distance;        // |handle - goal| <= this
  float success_reward;
};

struct DrawerOpenReward {
  float max_dist;                // Meta-World's maxDist (the pull), also the opening margin
  Tolerance opening;             // on |handle - goal|
  float caging_scale[3];         // the hand-to-handle error is scaled per axis
  Tolerance caging;              // margin = |(handle at q=0 - init_tcp) * scale| (EpisodeInit)
  float reward_scale;
  float success_distance;        // |handle - goal| <= success_distance + success_epsilon
  float success_epsilon;         // ours: the joint limit lands exactly on the threshold
};

struct DrawerCloseReward {
  float target_radius;           // in_place bounds (0, r)
  Sigmoid in_place_sigmoid;      // margin = | |obj_init - goal| - r | (EpisodeInit)
  float reach_radius;            // reach bounds (0, reach_radius)
  Sigmoid reach_sigmoid;         // margin = | |obj_init - init_tcp| - reach_radius | (EpisodeInit)
  float success_extra;           // success: |handle - goal| <= r + extra
  float success_reward;          // before reward_scale
  float reward_scale;
  float obj_init_offset[3];      // Meta-World's obj_init_pos = handle point at reset + this
};

struct TaskData {
  std::string source;            // the file it was read from
  std::string metaworld_commit, metaworld_policy_commit;
  float value_at_margin;         // tolerance() is this at `margin` beyond the bounds
  float gripper_distance_scale;  // obs[3] = clip((|pad_r - pad_l| + offset) / scale, 0, 1)
  float gripper_distance_offset; // Meta-World measures the claws, 3 mm outside each pad
  float hand_low[3], hand_high[3];  // the mocap target box
  float action_scale;            // mocap delta per step = clip(a, -1, 1) * action_scale
  int max_path_length;
  Geometry geometry;
  float door_pos[3], drawer_pos[3];  // the body that is not the task's object stays here
  TaskLayout layout[kTasks];
  DoorOpenReward door_open;
  DoorCloseReward door_close;
  DrawerOpenReward drawer_open;
  DrawerCloseReward drawer_close;
};

struct TaskDataError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Errors (TaskDataError) name the file, the line, the key and what was expected; unknown keys are
// errors too. builtin_task_data_path() is the data root's manipulation/tasks.toml.
TaskData load_task_data(const std::string& path);
TaskData parse_task_data(const std::string& text, const std::string& source);
std::string builtin_task_data_path();

// Fixed: the count configurations drawn, in order, from the task's own seed (Philox stream 0):
// the object body uniform in [object_low, object_high) per axis, the other body at its fixed place.
std::vector<TaskConfig> task_configs(const TaskData& data, Task task, int count = 50);

// Per-episode values Meta-World captures at reset. `first` is the state after the hand has
// settled at hand0 with the joints at their initial values (Meta-World's _reset_hand).
struct EpisodeInit {
  float obj_init[3];             // obj_init_pos: door tasks and drawer-open the object body; drawer-close the handle point + offset
  float hand_init[3];            // hand_init_pos: the configured start (cfg.hand0)
  float init_tcp[3];             // tcp after the hand settled (first.tcp)
  float in_place_margin;         // door-close |obj_init - goal|; drawer-close | |obj_init - goal| - r |
  float caging_margin;           // drawer-open |(goal + (0, max_dist, 0) - init_tcp) * scale|
  float reach_margin;            // drawer-close | |obj_init - init_tcp| - reach_radius |
  float max_pull_dist;           // door-open: xy distance handle to goal at reset (Meta-World records it; no term uses it)
};
EpisodeInit episode_init(const TaskData& data, Task task, const TaskConfig& cfg, const SceneState& first);

// The 25 numbers: [0:3] hand, [3] gripper opening (0.3 closed, 1 open), [4:7] the task's object handle point,
// [7:11] its quaternion, [11:14] the other object's handle point, [14:18] its quaternion,
// [18:21] goal, [21:25] zeros. Door quaternion: Meta-World's, scipy's (x, y, z, w) of the handle
// geom's frame; drawer quaternion: the drawer link's (w, x, y, z), as the authors' env has them
// in all four tasks (Meta-World's own drawer-close reports zeros there).
void observation(const TaskData& data, Task task, const TaskConfig& cfg, const SceneState& s, float obs[kObsDim]);
// The same, with the door's quaternion as observed (door_observed_quat of s.door_quat) given:
// the env keeps it per instance while the door does not move.
void observation(const TaskData& data, Task task, const TaskConfig& cfg, const SceneState& s,
                 const float door_quat_xyzw[4], float obs[kObsDim]);
// The observation's door quaternion: scipy's (x, y, z, w) of the handle geom's frame, for the
// door link's orientation (w, x, y, z).
void door_observed_quat(const TaskData& data, const float door_quat_wxyz[4], float out_xyzw[4]);

struct StepResult {
  float reward;
  bool success;
};
StepResult reward(const TaskData& data, Task task, const TaskConfig& cfg, const EpisodeInit& init,
                  const SceneState& s, const float action[kActDim]);

// The Meta-World v2 scripted policies, on the observation; action unclipped (the env clips).
// Drawer-open and drawer-close as the spec has them; door-open the spec's with one rule first
// (rise while in front of the handle and low; tasks.cpp says why). Door-close is v2.0.0's policy,
// straight to the goal with p = 25: the spec's waypoint version (a later commit) never reaches
// the door in our kinematic check (tasks.cpp says why); it is door_close_waypoint_target().
void expert_action(Task task, const float obs[kObsDim], float action[kActDim]);
// The expert's waypoint: writes the point it heads for and its gain p (action[0:3] =
// p (target - hand)); returns the phase, 0 = the first branch of the policy's if-chain.
int expert_target(Task task, const float obs[kObsDim], float target[3], float* gain);
// The spec's door-close waypoints (Meta-World at policy_commit): 0 rise (hand right of the door
// point, low), 1 cross over in xy, 2 drop beside the door point, 3 push to the goal.
int door_close_waypoint_target(const float obs[kObsDim], float target[3], float* gain);

// ---- pieces, exposed for tests and for whoever builds a SceneState from joint values ----

// reward_utils (Meta-World's copy of dm_control's rewards utilities).
float sigmoid(float x, float value_at_1, Sigmoid kind);
float tolerance(float x, const Tolerance& t, float value_at_margin);
float hamacher_product(float a, float b);  // a b / (a + b - a b); 0 when both are 0

// The handle points and orientations from the bodies' placement and the joint values.
void door_handle_point(const TaskData& data, const float door_pos[3], float angle, float out[3]);
void door_link_quat(float angle, float out_wxyz[4]);
void drawer_handle_point(const TaskData& data, const float drawer_pos[3], float q, float out[3]);
// scipy's Rotation.from_matrix(...).as_quat() of the rotation q (w, x, y, z): (x, y, z, w), with
// scipy's choice of sign.
void scipy_quat_xyzw(const float q_wxyz[4], float out_xyzw[4]);

}  // namespace qmp::sim::manipulation
