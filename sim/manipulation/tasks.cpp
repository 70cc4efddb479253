#include "sim/manipulation/tasks.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "kernels/rng.hpp"
#include "sim/io/data_path.hpp"
#include "sim/io/text_file.hpp"
#include "sim/io/toml_text.hpp"

namespace qmp::sim::manipulation {

const char* task_name(Task task) {
  switch (task) {
    case Task::kDoorOpen: return "door-open";
    case Task::kDoorClose: return "door-close";
    case Task::kDrawerOpen: return "drawer-open";
    case Task::kDrawerClose: return "drawer-close";
  }
  return "?";
}

// ---- the data file ---------------------------------------------------------------------------

namespace {

[[noreturn]] void fail(const std::string& msg) { throw TaskDataError(msg); }

std::string fmt_num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// One table of the file: every read names file:line and the dotted key, and finish() refuses
// the keys nobody read, so a misspelt key is an error, not a silent default.
class Table {
 public:
  Table(const std::string& source, const toml::table& t, std::string path)
      : source_(source), t_(t), path_(std::move(path)) {}

  std::string where(const toml::node& n) const {
    return source_ + ":" + std::to_string(n.source().begin.line);
  }
  std::string name(const char* key) const { return path_.empty() ? key : path_ + "." + key; }

  const toml::node& need(const char* key) {
    used_.insert(key);
    const toml::node* n = t_.get(key);
    if (!n) fail(where(t_) + ": " + name(key) + " is missing");
    return *n;
  }

  double number(const char* key, double lo, double hi) {
    const toml::node& n = need(key);
    return number_at(n, name(key), lo, hi);
  }
  double number_at(const toml::node& n, const std::string& what, double lo, double hi) const {
    const std::string expected = "expected a number in [" + fmt_num(lo) + ", " + fmt_num(hi) + "]";
    if (!n.is_number()) fail(where(n) + ": " + what + " must be a number (" + expected + ")");
    const double v = n.value<double>().value();
    if (!(v >= lo && v <= hi)) fail(where(n) + ": " + what + " = " + fmt_num(v) + " is out of range (" + expected + ")");
    return v;
  }

  void vec(const char* key, float* out, int size, double lo, double hi) { vec_at(need(key), name(key), out, size, lo, hi); }
  void vec_at(const toml::node& n, const std::string& what, float* out, int size, double lo, double hi) const {
    const toml::array* a = n.as_array();
    if (!a || static_cast<int>(a->size()) != size)
      fail(where(n) + ": " + what + " must be an array of " + std::to_string(size) + " numbers");
    for (int i = 0; i < size; ++i)
      out[i] = static_cast<float>(number_at(*a->get(i), what + "[" + std::to_string(i) + "]", lo, hi));
  }

  std::string string(const char* key) {
    const toml::node& n = need(key);
    if (!n.is_string()) fail(where(n) + ": " + name(key) + " must be a string");
    return n.as_string()->get();
  }

  uint64_t seed(const char* key) {
    const toml::node& n = need(key);
    if (!n.is_integer() || n.as_integer()->get() < 0)
      fail(where(n) + ": " + name(key) + " must be a non-negative integer");
    return static_cast<uint64_t>(n.as_integer()->get());
  }

  Sigmoid sigmoid(const char* key) { return sigmoid_at(need(key), name(key)); }
  Sigmoid sigmoid_at(const toml::node& n, const std::string& what) const {
    const toml::value<std::string>* s = n.as_string();
    if (s && s->get() == "gaussian") return Sigmoid::kGaussian;
    if (s && s->get() == "long_tail") return Sigmoid::kLongTail;
    fail(where(n) + ": " + what + " must be \"gaussian\" or \"long_tail\"");
  }

  // { bounds = [lo, hi], margin = m, sigmoid = "..." }
  Tolerance tolerance(const char* key) {
    Table t = sub(key);
    Tolerance out;
    float b[2];
    t.vec("bounds", b, 2, 0.0, 10.0);
    if (b[0] > b[1]) fail(where(t.t_) + ": " + t.name("bounds") + " must have lower <= upper");
    out.lo = b[0];
    out.hi = b[1];
    out.margin = static_cast<float>(t.number("margin", 0.0, 10.0));
    out.sigmoid = t.sigmoid("sigmoid");
    t.finish();
    return out;
  }

  Table sub(const char* key) {
    const toml::node& n = need(key);
    const toml::table* t = n.as_table();
    if (!t) fail(where(n) + ": " + name(key) + " must be a table");
    return Table(source_, *t, name(key));
  }

  void finish() const {
    for (auto&& [k, n] : t_) {
      if (!used_.count(std::string(k.str())))
        fail(where(n) + ": unknown key " + name(std::string(k.str()).c_str()));
    }
  }

 private:
  const std::string& source_;
  const toml::table& t_;
  std::string path_;
  std::set<std::string> used_;
};

constexpr double kPos = 10.0;  // any position or offset, |x| <= 10 m

void read_layout(Table t, TaskLayout& out) {
  out.seed = t.seed("seed");
  t.vec("object_low", out.object_low, 3, -kPos, kPos);
  t.vec("object_high", out.object_high, 3, -kPos, kPos);
  for (int i = 0; i < 3; ++i)
    if (out.object_low[i] > out.object_high[i])
      fail(t.where(t.need("object_high")) + ": " + t.name("object_high") + " must be >= object_low on every axis");
  t.vec("goal_offset", out.goal_offset, 3, -kPos, kPos);
  t.vec("hand_init", out.hand_init, 3, -kPos, kPos);
  out.door_angle0 = static_cast<float>(t.number("door_angle0", -2.0, 0.0));
  out.drawer_q0 = static_cast<float>(t.number("drawer_q0", -0.16, 0.0));
  t.finish();
}

float num(Table& t, const char* key, double lo = 0.0, double hi = 100.0) { return static_cast<float>(t.number(key, lo, hi)); }

}  // namespace

TaskData parse_task_data(const std::string& text, const std::string& source) {
  toml::table root;
  std::string syntax_error;
  if (!io::parse_toml(text, source, root, &syntax_error)) fail(syntax_error);
  TaskData d;
  d.source = source;
  Table top(source, root, "");

  {
    Table t = top.sub("metaworld");
    d.metaworld_commit = t.string("commit");
    d.metaworld_policy_commit = t.string("policy_commit");
    t.finish();
  }
  {
    Table t = top.sub("common");
    d.value_at_margin = num(t, "value_at_margin", 1e-6, 1.0 - 1e-6);
    d.gripper_distance_scale = num(t, "gripper_distance_scale", 1e-6, 10.0);
    d.gripper_distance_offset = num(t, "gripper_distance_offset", 0.0, 1.0);
    t.vec("hand_low", d.hand_low, 3, -kPos, kPos);
    t.vec("hand_high", d.hand_high, 3, -kPos, kPos);
    d.action_scale = num(t, "action_scale", 0.0, 1.0);
    d.max_path_length = static_cast<int>(t.number("max_path_length", 1, 1e7));
    t.finish();
  }
  {
    Table t = top.sub("geometry");
    Geometry& g = d.geometry;
    t.vec("door_hinge", g.door_hinge, 3, -kPos, kPos);
    t.vec("door_handle", g.door_handle, 3, -kPos, kPos);
    t.vec("door_handle_quat", g.door_handle_quat, 4, -1.0, 1.0);
    t.vec("door_angle_range", g.door_angle_range, 2, -7.0, 7.0);
    t.vec("drawer_link", g.drawer_link, 3, -kPos, kPos);
    t.vec("drawer_handle", g.drawer_handle, 3, -kPos, kPos);
    t.vec("drawer_q_range", g.drawer_q_range, 2, -kPos, kPos);
    t.finish();
  }
  {
    Table t = top.sub("scene");
    t.vec("door_pos", d.door_pos, 3, -kPos, kPos);
    t.vec("drawer_pos", d.drawer_pos, 3, -kPos, kPos);
    t.finish();
  }

  // door-open
  {
    Table t = top.sub("door_open");
    Table r = t.sub("reward");
    DoorOpenReward& o = d.door_open;
    r.vec("handle_offset", o.handle_offset, 3, -kPos, kPos);
    o.floor_radius = num(r, "floor_radius");
    o.floor_log_scale = num(r, "floor_log_scale");
    o.floor_log_offset = num(r, "floor_log_offset", -100.0, 100.0);
    o.above_floor = r.tolerance("above_floor");
    o.above_floor_margin_per_floor = num(r, "above_floor_margin_per_floor");
    r.vec("in_place_offset", o.in_place_offset, 3, -kPos, kPos);
    o.in_place = r.tolerance("in_place");
    o.tried_angle = num(r, "tried_angle", -7.0, 7.0);
    o.tried_weight = num(r, "tried_weight");
    o.opened_angle = num(r, "opened_angle", -7.0, 7.0);
    o.opened = r.tolerance("opened");
    o.opened_weight = num(r, "opened_weight");
    o.ready_grab_weight = num(r, "ready_grab_weight");
    o.open_weight = num(r, "open_weight");
    o.success_x = num(r, "success_x");
    o.success_reward = num(r, "success_reward", -1000.0, 1000.0);
    r.finish();
    read_layout(t, d.layout[0]);  // finish() there covers "reward" as read
  }
  // door-close
  {
    Table t = top.sub("door_close");
    Table r = t.sub("reward");
    DoorCloseReward& o = d.door_close;
    o.target_radius = num(r, "target_radius");
    o.in_place_sigmoid = r.sigmoid("in_place_sigmoid");
    o.hand_bounds_fraction = num(r, "hand_bounds_fraction");
    o.hand_margin_extra = num(r, "hand_margin_extra");
    o.hand_sigmoid = r.sigmoid("hand_sigmoid");
    o.hand_weight = num(r, "hand_weight");
    o.in_place_weight = num(r, "in_place_weight");
    o.success_distance = num(r, "success_distance");
    o.success_reward = num(r, "success_reward", -1000.0, 1000.0);
    r.finish();
    read_layout(t, d.layout[1]);
  }
  // drawer-open
  {
    Table t = top.sub("drawer_open");
    Table r = t.sub("reward");
    DrawerOpenReward& o = d.drawer_open;
    o.max_dist = num(r, "max_dist");
    o.opening = r.tolerance("opening");
    r.vec("caging_scale", o.caging_scale, 3, 0.0, 100.0);
    o.caging = r.tolerance("caging");
    o.reward_scale = num(r, "reward_scale");
    o.success_distance = num(r, "success_distance");
    o.success_epsilon = num(r, "success_epsilon", 0.0, 0.1);
    r.finish();
    read_layout(t, d.layout[2]);
  }
  // drawer-close
  {
    Table t = top.sub("drawer_close");
    Table r = t.sub("reward");
    DrawerCloseReward& o = d.drawer_close;
    o.target_radius = num(r, "target_radius");
    o.in_place_sigmoid = r.sigmoid("in_place_sigmoid");
    o.reach_radius = num(r, "reach_radius");
    o.reach_sigmoid = r.sigmoid("reach_sigmoid");
    o.success_extra = num(r, "success_extra");
    o.success_reward = num(r, "success_reward", -1000.0, 1000.0);
    o.reward_scale = num(r, "reward_scale");
    r.vec("obj_init_offset", o.obj_init_offset, 3, -kPos, kPos);
    r.finish();
    read_layout(t, d.layout[3]);
  }
  top.finish();
  return d;
}

TaskData load_task_data(const std::string& path) {
  std::string text;
  try {
    text = io::read_text_file(path, io::kMaxConfigBytes, "manipulation task data file");
  } catch (const io::InputFileError& e) {
    fail(e.what());
  }
  return parse_task_data(text, path);
}

std::string builtin_task_data_path() { return io::data_path("manipulation/tasks.toml"); }

// ---- configurations ---------------------------------------------------------------------------

std::vector<TaskConfig> task_configs(const TaskData& data, Task task, int count) {
  const TaskLayout& l = data.layout[static_cast<int>(task)];
  kernels::RngStream rng(l.seed, 0);
  std::vector<TaskConfig> out(static_cast<size_t>(std::max(count, 0)));
  for (TaskConfig& c : out) {
    float obj[3];
    for (int i = 0; i < 3; ++i) obj[i] = rng.uniform(l.object_low[i], l.object_high[i]);
    const bool door = is_door_task(task);
    for (int i = 0; i < 3; ++i) {
      c.door_pos[i] = door ? obj[i] : data.door_pos[i];
      c.drawer_pos[i] = door ? data.drawer_pos[i] : obj[i];
      c.hand0[i] = l.hand_init[i];
      c.goal[i] = obj[i] + l.goal_offset[i];  // Meta-World: _target_pos = obj_init_pos + offset
    }
    c.door_angle0 = l.door_angle0;
    c.drawer_q0 = l.drawer_q0;
  }
  return out;
}

// ---- geometry ---------------------------------------------------------------------------------

void door_link_quat(float angle, float q[4]) {
  q[0] = std::cos(0.5f * angle);
  q[1] = 0;
  q[2] = 0;
  q[3] = std::sin(0.5f * angle);
}

void door_handle_point(const TaskData& data, const float door_pos[3], float angle, float out[3]) {
  const Geometry& g = data.geometry;
  const float c = std::cos(angle), s = std::sin(angle);
  out[0] = door_pos[0] + g.door_hinge[0] + c * g.door_handle[0] - s * g.door_handle[1];
  out[1] = door_pos[1] + g.door_hinge[1] + s * g.door_handle[0] + c * g.door_handle[1];
  out[2] = door_pos[2] + g.door_hinge[2] + g.door_handle[2];
}

void drawer_handle_point(const TaskData& data, const float drawer_pos[3], float q, float out[3]) {
  const Geometry& g = data.geometry;
  for (int i = 0; i < 3; ++i) out[i] = drawer_pos[i] + g.drawer_link[i] + g.drawer_handle[i];
  out[1] += q;
}

void scipy_quat_xyzw(const float qf[4], float out[4]) {
  // Rotation matrix of the unit quaternion, then scipy's Rotation.from_matrix (Markley's method:
  // the branch of the largest of the diagonal and the trace), so sign choices match Meta-World.
  double q[4] = {qf[0], qf[1], qf[2], qf[3]};
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= n;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double m[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                          {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                          {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
  const double dec[4] = {m[0][0], m[1][1], m[2][2], m[0][0] + m[1][1] + m[2][2]};
  int choice = 0;
  for (int k = 1; k < 4; ++k)
    if (dec[k] > dec[choice]) choice = k;  // numpy argmax: the first of equal maxima
  double r[4];
  if (choice != 3) {
    const int i = choice, j = (i + 1) % 3, k = (j + 1) % 3;
    r[i] = 1 - dec[3] + 2 * m[i][i];
    r[j] = m[j][i] + m[i][j];
    r[k] = m[k][i] + m[i][k];
    r[3] = m[k][j] - m[j][k];
  } else {
    r[0] = m[2][1] - m[1][2];
    r[1] = m[0][2] - m[2][0];
    r[2] = m[1][0] - m[0][1];
    r[3] = 1 + dec[3];
  }
  const double rn = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
  for (int k = 0; k < 4; ++k) out[k] = static_cast<float>(r[k] / rn);
}

// ---- reward utilities -------------------------------------------------------------------------

namespace {
// The scale sigmoid() applies to x for value_at_1 v. Every call qmp makes passes the data file's
// value_at_margin, so each thread keeps the last scale of each kind instead of taking a log and
// a square root per call (the same numbers).
double sigmoid_scale(double v, Sigmoid kind) {
  const int k = kind == Sigmoid::kGaussian ? 0 : 1;
  thread_local double last_v[2] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  thread_local double last_scale[2];
  if (!(v == last_v[k])) {
    last_scale[k] = k == 0 ? std::sqrt(-2.0 * std::log(v)) : std::sqrt(1.0 / v - 1.0);
    last_v[k] = v;
  }
  return last_scale[k];
}
}  // namespace

float sigmoid(float x, float value_at_1, Sigmoid kind) {
  const double v = value_at_1, d = x;
  const double scale = sigmoid_scale(v, kind);
  if (kind == Sigmoid::kGaussian) return static_cast<float>(std::exp(-0.5 * (d * scale) * (d * scale)));
  return static_cast<float>(1.0 / ((d * scale) * (d * scale) + 1.0));
}

float tolerance(float x, const Tolerance& t, float value_at_margin) {
  const bool in_bounds = t.lo <= x && x <= t.hi;
  if (in_bounds) return 1.0f;
  if (t.margin == 0) return 0.0f;  // Meta-World: 0 outside the bounds when there is no margin
  const double d = (x < t.lo ? double(t.lo) - x : double(x) - t.hi) / t.margin;
  return sigmoid(static_cast<float>(d), value_at_margin, t.sigmoid);
}

float hamacher_product(float a, float b) {
  assert(a >= 0 && a <= 1 && b >= 0 && b <= 1);
  const double den = double(a) + b - double(a) * b;
  return den > 0 ? static_cast<float>(double(a) * b / den) : 0.0f;
}

// ---- per episode, observation, reward ---------------------------------------------------------

namespace {

double dist3(const float a[3], const float b[3]) {
  double s = 0;
  for (int i = 0; i < 3; ++i) s += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  return std::sqrt(s);
}

void copy3(float* dst, const float* src) { std::copy(src, src + 3, dst); }

void quat_mul(const float a[4], const float b[4], float out[4]) {
  out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

Tolerance with_margin(Tolerance t, float margin) {
  t.margin = margin;
  return t;
}

}  // namespace

EpisodeInit episode_init(const TaskData& data, Task task, const TaskConfig& cfg, const SceneState& first) {
  EpisodeInit e{};
  copy3(e.hand_init, cfg.hand0);
  copy3(e.init_tcp, first.tcp);
  switch (task) {
    case Task::kDoorOpen: {
      copy3(e.obj_init, cfg.door_pos);
      const double dx = double(first.door_handle[0]) - cfg.goal[0], dy = double(first.door_handle[1]) - cfg.goal[1];
      e.max_pull_dist = static_cast<float>(std::sqrt(dx * dx + dy * dy));
      break;
    }
    case Task::kDoorClose:
      copy3(e.obj_init, cfg.door_pos);
      e.in_place_margin = static_cast<float>(dist3(e.obj_init, cfg.goal));
      break;
    case Task::kDrawerOpen: {
      const DrawerOpenReward& r = data.drawer_open;
      copy3(e.obj_init, cfg.drawer_pos);
      // Meta-World: handle_pos_init = target + (0, maxDist, 0), against the tcp at reset.
      double s = 0;
      for (int i = 0; i < 3; ++i) {
        const double h = double(cfg.goal[i]) + (i == 1 ? r.max_dist : 0.0);
        const double v = (h - e.init_tcp[i]) * r.caging_scale[i];
        s += v * v;
      }
      e.caging_margin = static_cast<float>(std::sqrt(s));
      break;
    }
    case Task::kDrawerClose: {
      const DrawerCloseReward& r = data.drawer_close;
      for (int i = 0; i < 3; ++i) e.obj_init[i] = first.drawer_handle[i] + r.obj_init_offset[i];
      e.in_place_margin = static_cast<float>(std::abs(dist3(e.obj_init, cfg.goal) - r.target_radius));
      e.reach_margin = static_cast<float>(std::abs(dist3(e.obj_init, e.init_tcp) - r.reach_radius));
      break;
    }
  }
  return e;
}

// One compiled copy for every caller (the env's DoorMemo and observation() below): an inlined
// copy may contract its products into FMAs differently, and the memo must give the same bits.
[[gnu::noinline]] void door_observed_quat(const TaskData& data, const float door_quat_wxyz[4], float out_xyzw[4]) {
  float qh[4];
  quat_mul(door_quat_wxyz, data.geometry.door_handle_quat, qh);  // the handle geom's frame in the world
  scipy_quat_xyzw(qh, out_xyzw);
}

void observation(const TaskData& data, Task task, const TaskConfig& cfg, const SceneState& s, float obs[kObsDim]) {
  float door_quat[4];
  door_observed_quat(data, s.door_quat, door_quat);
  observation(data, task, cfg, s, door_quat, obs);
}

// noinline: as door_observed_quat, one copy for the env and for the overload above.
[[gnu::noinline]] void observation(const TaskData& data, Task task, const TaskConfig& cfg, const SceneState& s,
                                   const float door_quat_xyzw[4], float obs[kObsDim]) {
  copy3(obs, s.hand);
  obs[3] = static_cast<float>(
      std::clamp((dist3(s.pad_r, s.pad_l) + data.gripper_distance_offset) / data.gripper_distance_scale, 0.0, 1.0));
  float door[7], drawer[7];
  copy3(door, s.door_handle);
  std::copy(door_quat_xyzw, door_quat_xyzw + 4, door + 3);
  copy3(drawer, s.drawer_handle);
  std::copy(s.drawer_quat, s.drawer_quat + 4, drawer + 3);
  // The object of interest first (the spec: the authors put the door there for the door tasks).
  const float* first = is_door_task(task) ? door : drawer;
  const float* second = is_door_task(task) ? drawer : door;
  std::copy(first, first + 7, obs + 4);
  std::copy(second, second + 7, obs + 11);
  copy3(obs + 18, cfg.goal);
  std::fill(obs + 21, obs + kObsDim, 0.0f);
}

StepResult reward(const TaskData& data, Task task, const TaskConfig& cfg, const EpisodeInit& init,
                  const SceneState& s, const float action[kActDim]) {
  const float vm = data.value_at_margin;
  const float* goal = cfg.goal;
  switch (task) {
    case Task::kDoorOpen: {
      // sawyer_door_v2.py _reward_pos / compute_reward; obs[0:3] is the hand, not the tcp.
      const DoorOpenReward& r = data.door_open;
      const float* hand = s.hand;
      float door[3];
      for (int i = 0; i < 3; ++i) door[i] = s.door_handle[i] + r.handle_offset[i];
      const double radius = std::hypot(double(hand[0]) - door[0], double(hand[1]) - door[1]);
      // A funnel: far from the handle the hand must stay high, so it does not hit the handle.
      const double floor = radius <= r.floor_radius ? 0.0 : r.floor_log_scale * std::log(radius - r.floor_radius) + r.floor_log_offset;
      const float above_floor =
          hand[2] >= floor ? 1.0f
                           : tolerance(static_cast<float>(floor - hand[2]),
                                       with_margin(r.above_floor, static_cast<float>(floor * r.above_floor_margin_per_floor)), vm);
      float d[3];
      for (int i = 0; i < 3; ++i) d[i] = hand[i] - door[i] - r.in_place_offset[i];
      const float zero[3] = {0, 0, 0};
      const float in_place = tolerance(static_cast<float>(dist3(d, zero)), r.in_place, vm);
      const float ready = hamacher_product(above_floor, in_place);
      const float theta = s.door_angle;
      const float opened = r.tried_weight * (theta < r.tried_angle ? 1.0f : 0.0f) +
                           r.opened_weight * tolerance(r.opened_angle + theta, r.opened, vm);
      const float grab = (std::clamp(action[3], -1.0f, 1.0f) + 1.0f) / 2.0f;
      float rew = r.ready_grab_weight * hamacher_product(ready, grab) + r.open_weight * opened;
      // Success is the handle's x near the goal's: a window of angles, not "at least open".
      const bool success = std::abs(double(s.door_handle[0]) - goal[0]) <= r.success_x;
      if (success) rew = r.success_reward;
      return {rew, success};
    }
    case Task::kDoorClose: {
      const DoorCloseReward& r = data.door_close;
      const double tcp_to_target = dist3(s.tcp, goal);
      const double obj_to_target = dist3(s.door_handle, goal);
      const float in_place = tolerance(static_cast<float>(obj_to_target),
                                       {0, r.target_radius, init.in_place_margin, r.in_place_sigmoid}, vm);
      const float hand_margin = static_cast<float>(dist3(init.hand_init, s.door_handle) + r.hand_margin_extra);
      const float hand_in_place = tolerance(static_cast<float>(tcp_to_target),
                                            {0, r.hand_bounds_fraction * r.target_radius, hand_margin, r.hand_sigmoid}, vm);
      float rew = r.hand_weight * hand_in_place + r.in_place_weight * in_place;
      if (obj_to_target < r.target_radius) rew = r.success_reward;  // a tighter radius than success
      return {rew, obj_to_target <= r.success_distance};
    }
    case Task::kDrawerOpen: {
      // sawyer_drawer_open_v2.py compute_reward: the caging error uses the hand (obs[0:3]) but its
      // margin the tcp at reset, as Meta-World has it.
      const DrawerOpenReward& r = data.drawer_open;
      const double handle_error = dist3(s.drawer_handle, goal);
      const float opening = tolerance(static_cast<float>(handle_error), r.opening, vm);
      double ss = 0;
      for (int i = 0; i < 3; ++i) {
        const double v = (double(s.drawer_handle[i]) - s.hand[i]) * r.caging_scale[i];
        ss += v * v;
      }
      const float caging = tolerance(static_cast<float>(std::sqrt(ss)), with_margin(r.caging, init.caging_margin), vm);
      const float rew = r.reward_scale * (caging + opening);
      return {rew, handle_error <= double(r.success_distance) + r.success_epsilon};
    }
    case Task::kDrawerClose: {
      const DrawerCloseReward& r = data.drawer_close;
      const double target_to_obj = dist3(s.drawer_handle, goal);
      const float in_place = tolerance(static_cast<float>(target_to_obj),
                                       {0, r.target_radius, init.in_place_margin, r.in_place_sigmoid}, vm);
      const double tcp_to_obj = dist3(s.drawer_handle, s.tcp);
      float reach = tolerance(static_cast<float>(tcp_to_obj), {0, r.reach_radius, init.reach_margin, r.reach_sigmoid}, vm);
      const float gripper_closed = std::clamp(action[3], 0.0f, 1.0f);
      reach = hamacher_product(reach, gripper_closed);
      const bool success = target_to_obj <= double(r.target_radius) + r.success_extra;
      float rew = success ? r.success_reward : hamacher_product(reach, in_place);
      return {rew * r.reward_scale, success};
    }
  }
  return {0.0f, false};
}

// ---- the scripted experts ---------------------------------------------------------------------
// Meta-World's policies (metaworld/policies/sawyer_<task>_v2_policy.py; door-close at the data
// file's policy_commit, the others at its commit): each picks a waypoint from an if-chain and
// returns p (target - hand); policy.py move(). Their constants stay here, with the code that
// reads them: they are the policies' own, not the tasks'.
//
// Door-close: v2.0.0's policy heads straight for the goal (its waypoints are commented out);
// Meta-World's scripted-policy test expects 0.99 success from it. The waypoint version (later
// commits, the spec's) hands its last phase back to its first as soon as the hand passes 5 cm
// beyond the handle in x, which is before the gripper reaches the panel unless the gripper is
// wide: in the kinematic test it never closes the door. It stays below as
// door_close_waypoint_target().

int expert_target(Task task, const float obs[kObsDim], float t[3], float* gain) {
  const float* hand = obs;
  const float* obj = obs + 4;
  const float* goal = obs + 18;
  auto set = [&](const float* base, float dx, float dy, float dz) {
    t[0] = base[0] + dx;
    t[1] = base[1] + dy;
    t[2] = base[2] + dz;
  };
  switch (task) {
    case Task::kDoorOpen: {  // sawyer_door_open_v2_policy.py:27-46, after one rule of ours
      *gain = 25.0f;
      const float door[3] = {obj[0] - 0.05f, obj[1], obj[2]};
      // Ours: in the authors' layout (door x in [-0.1, 0]) the hand can start in front of the
      // handle and within 12 cm of it, where Meta-World's chain skips its rise and the claws
      // hit the bar on the way in. So while the hand is low, in front of the door point and on
      // its -x side (where it starts, and never is once the door swings), it rises straight up first.
      // (The x test keeps the rule out of the swing, where the hand trails the handle in +x.)
      // Meta-World's own scene in MuJoCo 2.2, 50 doors in the authors' layout: 25/50 as written,
      // 50/50 with this rule (tools/metaworld_door_open.cpp).
      if (hand[0] < door[0] && hand[1] < door[1] - 0.03f && hand[2] < door[2] + 0.15f) {
        t[0] = hand[0];
        t[1] = hand[1];
        t[2] = door[2] + 0.2f;
        return 0;
      }
      if (std::hypot(hand[0] - door[0], hand[1] - door[1]) > 0.12f) {
        set(door, 0.06f, 0.02f, 0.2f);  // above the gap between handle and door
        return 1;
      }
      if (std::abs(hand[2] - door[2]) > 0.04f) {
        set(door, 0.06f, 0.02f, 0.0f);  // drop into it
        return 2;
      }
      set(door, 0, 0, 0);  // push the handle toward the hinge side: the door swings open
      return 3;
    }
    case Task::kDoorClose:  // sawyer_door_close_v2_policy.py:28, 54: straight to the goal
      *gain = 25.0f;
      set(goal, 0, 0, 0);
      return 0;
    case Task::kDrawerOpen: {  // sawyer_drawer_open_v2_policy.py:29-44
      const float drwr[3] = {obj[0], obj[1], obj[2] - 0.02f};
      if (std::hypot(hand[0] - drwr[0], hand[1] - drwr[1]) > 0.06f) {
        *gain = 4.0f;
        set(drwr, 0, 0, 0.3f);  // above the handle
        return 0;
      }
      if (std::abs(hand[2] - drwr[2]) > 0.04f) {
        *gain = 4.0f;
        set(drwr, 0, 0, 0);  // down around it, the gripper open
        return 1;
      }
      *gain = 50.0f;  // pull hard
      set(drwr, 0, -0.06f, 0);
      return 2;
    }
    case Task::kDrawerClose: {  // sawyer_drawer_close_v2_policy.py:27-50
      *gain = 25.0f;
      const float drwr[3] = {obj[0], obj[1], obj[2] - 0.02f};
      if (hand[1] > drwr[1]) {  // above the open drawer, beyond its handle
        if (hand[2] < drwr[2] + 0.23f) {
          t[0] = hand[0], t[1] = hand[1], t[2] = drwr[2] + 0.5f;
          return 0;
        }
        set(drwr, 0, -0.075f, 0.23f);  // in front of the handle, high
        return 1;
      }
      if (std::abs(hand[2] - drwr[2]) > 0.04f) {
        set(drwr, 0, -0.075f, 0);
        return 2;
      }
      set(drwr, 0, 0, 0);  // push it in
      return 3;
    }
  }
  t[0] = hand[0], t[1] = hand[1], t[2] = hand[2];
  *gain = 0.0f;
  return 0;
}

int door_close_waypoint_target(const float obs[kObsDim], float t[3], float* gain) {
  // MWP sawyer_door_close_v2_policy.py:24-52.
  const float* hand = obs;
  const float* obj = obs + 4;
  const float* goal = obs + 18;
  *gain = 25.0f;
  const float door[3] = {obj[0] + 0.05f, obj[1] + 0.12f, obj[2] + 0.1f};
  if (hand[0] > door[0]) {
    if (hand[2] < door[2] + 0.2f) {
      t[0] = hand[0], t[1] = hand[1], t[2] = door[2] + 0.25f;  // rise above the door
      return 0;
    }
    t[0] = door[0] - 0.02f, t[1] = door[1], t[2] = hand[2];  // cross over in xy, high
    return 1;
  }
  if (std::abs(hand[2] - door[2]) > 0.04f) {
    t[0] = door[0] - 0.02f, t[1] = door[1], t[2] = door[2];  // beside the open door's outer face
    return 2;
  }
  t[0] = goal[0], t[1] = goal[1], t[2] = goal[2];  // push it shut
  return 3;
}

void expert_action(Task task, const float obs[kObsDim], float action[kActDim]) {
  float target[3], p;
  expert_target(task, obs, target, &p);
  for (int i = 0; i < 3; ++i) action[i] = p * (target[i] - obs[i]);
  action[3] = task == Task::kDrawerOpen ? -1.0f : 1.0f;  // drawer-open hooks with the gripper open
}

}  // namespace qmp::sim::manipulation
