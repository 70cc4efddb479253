#include "sim/maze/maze_model.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <deque>
#include <fstream>
#include <sstream>

#include "sim/io/data_path.hpp"
#include "sim/io/text_file.hpp"
#include "sim/io/toml_text.hpp"

namespace qmp::sim {

namespace {

std::string at_line(const std::string& source, const toml::node& n) {
  const auto& b = n.source().begin;
  return source + ":" + std::to_string(b.line);
}

[[noreturn]] void fail(const std::string& msg) { throw MazeFileError(msg); }

// Reads a non-negative integer pair [row, col] from tasks[k].<field>.
MazeCell read_cell(const std::string& source, const toml::table& task, int k, const char* field) {
  const std::string where = "tasks[" + std::to_string(k) + "]." + field;
  const toml::node* n = task.get(field);
  if (!n) fail(at_line(source, task) + ": " + where + " is missing (expected [row, col])");
  const toml::array* a = n->as_array();
  if (!a || a->size() != 2 || !(*a)[0].is_integer() || !(*a)[1].is_integer())
    fail(at_line(source, *n) + ": " + where + " must be a pair of integers [row, col]");
  const int64_t r = (*a)[0].as_integer()->get(), c = (*a)[1].as_integer()->get();
  if (r < -1000000 || r > 1000000 || c < -1000000 || c > 1000000)
    fail(at_line(source, *n) + ": " + where + " = [" + std::to_string(r) + ", " + std::to_string(c) + "] is out of range");
  return {static_cast<int>(r), static_cast<int>(c)};
}

// `name` and `description` (of the file or of a task) are optional one-line strings.
void check_label(const std::string& source, const toml::table& t, const std::string& field) {
  const std::string key = field.substr(field.rfind('.') + 1);
  const toml::node* n = t.get(key);
  if (!n) return;
  const toml::value<std::string>* s = n->as_string();
  if (!s || s->get().size() > kMaxLabelChars || s->get().find_first_of("\r\n") != std::string::npos)
    fail(at_line(source, *n) + ": " + field + " must be a one-line string of at most " + std::to_string(kMaxLabelChars) +
         " characters");
}

// A bound or a value as it would be written in the file (1e-06, 0.5, 10000000).
std::string fmt_num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string cell_str(MazeCell c) { return "(" + std::to_string(c.row) + ", " + std::to_string(c.col) + ")"; }

// The accepted range of one [physics] value. Values are checked as float, the type the
// physics uses, so a value that passes in double but under- or overflows in float (1e-46,
// 1e39) is refused. The bounds keep Box2D inside what it handles (no assert, no hang).
struct PhysicsRange {
  double lo, hi;
  const char* unit;
};

// Reads an optional number from [physics] into `out`, checked in float (or int) against `range`.
template <typename T>
void read_physics(const std::string& source, const toml::table& t, const char* key, PhysicsRange range, T& out) {
  const toml::node* n = t.get(key);
  if (!n) return;
  const std::string name = at_line(source, *n) + ": physics." + key;
  auto bound = [](double b) { return std::is_integral_v<T> ? std::to_string(static_cast<int64_t>(b)) : fmt_num(b); };
  const std::string expected = "expected " + std::string(std::is_integral_v<T> ? "an integer" : "a number") + " in [" +
                               bound(range.lo) + ", " + bound(range.hi) + "]" +
                               (range.unit[0] ? std::string(" ") + range.unit : std::string());
  if constexpr (std::is_integral_v<T>) {
    if (!n->is_integer()) fail(name + " must be an integer (" + expected + ")");
    const int64_t v = n->as_integer()->get();
    if (v < range.lo || v > range.hi) fail(name + " = " + std::to_string(v) + " is out of range (" + expected + ")");
    out = static_cast<T>(v);
  } else {
    const std::optional<double> v = n->value<double>();
    if (!v) fail(name + " must be a number (" + expected + ")");
    const float f = static_cast<float>(*v);
    if (!std::isfinite(f) || f < static_cast<float>(range.lo) || f > static_cast<float>(range.hi))
      fail(name + " = " + fmt_num(*v) + (std::isfinite(f) ? "" : " is not finite as float,") + " is out of range (" + expected + ")");
    out = f;
  }
}

// Merges wall cells into rectangles: maximal runs per row, then identical runs on consecutive
// rows stacked. Fewer static shapes mean fewer contacts and fewer seams for the disc to catch on.
void build_wall_boxes(MazeModel& m) {
  struct Run { int c0, c1, r0, r1; };
  std::vector<Run> open, done;
  for (int r = 0; r < m.rows; ++r) {
    std::vector<Run> row_runs;
    for (int c = 0; c < m.cols;) {
      if (!m.is_wall(r, c)) { ++c; continue; }
      int e = c;
      while (e + 1 < m.cols && m.is_wall(r, e + 1)) ++e;
      row_runs.push_back({c, e, r, r});
      c = e + 1;
    }
    std::vector<Run> next;
    for (Run& run : row_runs) {
      bool extended = false;
      for (Run& o : open)
        if (o.c0 == run.c0 && o.c1 == run.c1 && o.r1 == r - 1) { o.r1 = r; next.push_back(o); o.r1 = -2; extended = true; break; }
      if (!extended) next.push_back(run);
    }
    for (const Run& o : open)
      if (o.r1 != -2) done.push_back(o);
    open = std::move(next);
  }
  done.insert(done.end(), open.begin(), open.end());
  const float off = m.frame_offset;
  m.boxes.clear();
  for (const Run& b : done)
    m.boxes.push_back({0.5f * (b.r0 + b.r1) - off, 0.5f * (b.c0 + b.c1) - off, 0.5f * (b.r1 - b.r0 + 1), 0.5f * (b.c1 - b.c0 + 1)});
  // The frame around the grid (one cell thick), so that an open border still encloses.
  const float R = static_cast<float>(m.rows), C = static_cast<float>(m.cols);
  m.boxes.push_back({-1.0f - off, 0.5f * (C - 1) - off, 0.5f, 0.5f * C + 1.0f});  // above row 0
  m.boxes.push_back({R - off, 0.5f * (C - 1) - off, 0.5f, 0.5f * C + 1.0f});      // below the last row
  m.boxes.push_back({0.5f * (R - 1) - off, -1.0f - off, 0.5f * R, 0.5f});         // left of col 0
  m.boxes.push_back({0.5f * (R - 1) - off, C - off, 0.5f * R, 0.5f});             // right of the last col
}

}  // namespace

MazeCell MazeModel::cell_of(float x, float y) const {
  return {static_cast<int>(std::floor(x + frame_offset + 0.5f)), static_cast<int>(std::floor(y + frame_offset + 0.5f))};
}

std::vector<int> maze_bfs_distances(const MazeModel& m, MazeCell from) {
  std::vector<int> dist(static_cast<size_t>(m.rows) * m.cols, -1);
  if (m.is_wall(from.row, from.col)) return dist;
  std::deque<MazeCell> q{from};
  dist[static_cast<size_t>(from.row) * m.cols + from.col] = 0;
  constexpr int dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
  while (!q.empty()) {
    const MazeCell c = q.front();
    q.pop_front();
    const int d = dist[static_cast<size_t>(c.row) * m.cols + c.col];
    for (int k = 0; k < 4; ++k) {
      const int r = c.row + dr[k], cc = c.col + dc[k];
      if (m.is_wall(r, cc)) continue;
      int& dn = dist[static_cast<size_t>(r) * m.cols + cc];
      if (dn >= 0) continue;
      dn = d + 1;
      q.push_back({r, cc});
    }
  }
  return dist;
}

MazeModel parse_maze_model(std::string_view text, const std::string& source) {
  toml::table root;
  std::string syntax_error;
  if (!io::parse_toml(text, source, root, &syntax_error)) fail(syntax_error);
  MazeModel m;
  m.source = source;

  for (auto&& [key, node] : root) {
    const std::string_view k = key.str();
    if (k != "layout" && k != "tasks" && k != "physics" && k != "frame_offset" && k != "name" && k != "description")
      fail(at_line(source, node) + ": unknown key '" + std::string(k) +
           "' (expected layout, tasks, physics, frame_offset, name or description)");
  }

  check_label(source, root, "name");
  check_label(source, root, "description");

  // ---- layout ----
  const toml::node* layout_node = root.get("layout");
  if (!layout_node) fail(source + ": missing 'layout' (a multi-line string of '#' walls and 'O' free cells)");
  const toml::value<std::string>* layout = layout_node->as_string();
  if (!layout) fail(at_line(source, *layout_node) + ": 'layout' must be a string of '#' and 'O' rows");
  // File line of the layout's first row: the opening """ line, plus one when the string starts
  // right after the delimiter's newline (TOML trims that newline).
  int first_line = static_cast<int>(layout_node->source().begin.line);
  {
    std::istringstream all{std::string(text)};
    std::string line;
    for (int l = 1; std::getline(all, line); ++l)
      if (l == first_line) {
        const size_t col = layout_node->source().begin.column;  // 1-based, at the opening quote
        const size_t after = col - 1 + 3;
        if (after <= line.size() && line.find_first_not_of(" \t\r", after) == std::string::npos) ++first_line;
        break;
      }
  }
  std::vector<std::string> lines;
  {
    std::string s = layout->get();
    std::istringstream in(s);
    std::string line;
    while (std::getline(in, line)) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      lines.push_back(line);
    }
  }
  auto blank = [](const std::string& l) { return l.find_first_not_of(" \t") == std::string::npos; };
  size_t lead = 0;
  while (lead < lines.size() && blank(lines[lead])) ++lead;
  size_t end = lines.size();
  while (end > lead && blank(lines[end - 1])) --end;
  if (lead == end) fail(at_line(source, *layout_node) + ": 'layout' is empty (expected rows of '#' and 'O')");
  m.rows = static_cast<int>(end - lead);
  m.cols = static_cast<int>(lines[lead].size());
  if (m.rows > kMaxGridSide || m.cols > kMaxGridSide)
    fail(at_line(source, *layout_node) + ": layout is " + std::to_string(m.rows) + " rows x " + std::to_string(m.cols) +
         " cols (expected at most " + std::to_string(kMaxGridSide) + " per side)");
  m.wall.assign(static_cast<size_t>(m.rows) * m.cols, 0);
  for (int r = 0; r < m.rows; ++r) {
    const std::string& l = lines[lead + r];
    const std::string where = source + ":" + std::to_string(first_line + static_cast<int>(lead) + r) + ": layout row " + std::to_string(r);
    if (static_cast<int>(l.size()) != m.cols)
      fail(where + " has " + std::to_string(l.size()) + " cells, expected " + std::to_string(m.cols) +
           " like row 0 (the grid must be rectangular)");
    for (int c = 0; c < m.cols; ++c) {
      const char ch = l[c];
      if (ch == '#') m.wall[static_cast<size_t>(r) * m.cols + c] = 1;
      else if (ch != 'O' && ch != 'G')
        fail(where + ", col " + std::to_string(c) + ": unknown character '" +
             (ch >= 32 && ch < 127 ? std::string(1, ch) : "\\x" + std::to_string(static_cast<unsigned char>(ch))) +
             "' (expected '#' wall, 'O' free or 'G' free)");
    }
  }

  // ---- frame offset ----
  if (const toml::node* n = root.get("frame_offset")) {
    std::optional<double> v = n->value<double>();
    if (!v || !std::isfinite(*v) || *v < 0.0 || *v > 0.4)
      fail(at_line(source, *n) + ": frame_offset must be a number in [0, 0.4] (0 centres the agent on cells, D4RL uses 0.2)");
    m.frame_offset = static_cast<float>(*v);
  }

  // ---- physics ----
  if (const toml::node* n = root.get("physics")) {
    const toml::table* t = n->as_table();
    if (!t) fail(at_line(source, *n) + ": 'physics' must be a table");
    MazePhysics& p = m.physics;
    // Every physics value, its range and unit. Counts are bounded so that a step stays a
    // step (velocity_iterations = 1e7 hung); masses, forces and times so that every product
    // Box2D forms stays finite and above its tolerances in float.
    struct Field {
      const char* key;
      PhysicsRange range;
      float* f;
      int* i;
    };
    const Field fields[] = {
        {"radius", {0.01, 0.49, "(m)"}, &p.radius, nullptr},
        {"mass", {1e-3, 1e6, "(kg)"}, &p.mass, nullptr},
        {"joint_damping", {0.0, 1e6, "(N s/m)"}, &p.joint_damping, nullptr},
        {"gear", {0.0, 1e6, "(N per unit action)"}, &p.gear, nullptr},
        {"dt", {1e-4, 0.1, "(s)"}, &p.dt, nullptr},
        {"max_velocity", {1e-3, 100.0, "(m/s)"}, &p.max_velocity, nullptr},
        {"goal_radius", {1e-3, 1000.0, "(m)"}, &p.goal_radius, nullptr},
        {"max_episode_steps", {1, 1000000, "(steps)"}, nullptr, &p.max_episode_steps},
        {"reset_position_noise", {0.0, 0.49, "(m, 0 = none)"}, &p.reset_position_noise, nullptr},
        {"reset_velocity_noise", {0.0, 100.0, "(m/s, 0 = none)"}, &p.reset_velocity_noise, nullptr},
        {"velocity_iterations", {1, 100, "(Box2D solver iterations)"}, nullptr, &p.velocity_iterations},
        {"position_iterations", {1, 100, "(Box2D solver iterations)"}, nullptr, &p.position_iterations},
        {"wall_restitution", {0.0, 1.0, ""}, &p.wall_restitution, nullptr},
        {"restitution_threshold", {0.0, 100.0, "(m/s)"}, &p.restitution_threshold, nullptr},
        {"wall_inset", {0.0, 0.009, "(m, below Box2D's 0.01 polygon skin)"}, &p.wall_inset, nullptr},
        {"wall_margin", {0.0, 0.009, "(m)"}, &p.wall_margin, nullptr},
        {"wall_depth_rebound", {0.0, 1000.0, "(1/s)"}, &p.wall_depth_rebound, nullptr},
    };
    for (auto&& [key, node] : *t) {
      bool known = key.str() == "continuous_collision";
      for (const Field& f : fields) known |= key.str() == f.key;
      if (!known) {
        std::string list;
        for (const Field& f : fields) list += (list.empty() ? "" : ", ") + std::string(f.key);
        fail(at_line(source, node) + ": unknown key 'physics." + std::string(key.str()) + "' (expected one of: " + list +
             ", continuous_collision)");
      }
    }
    for (const Field& f : fields) {
      if (f.f) read_physics(source, *t, f.key, f.range, *f.f);
      else read_physics(source, *t, f.key, f.range, *f.i);
    }
    if (const toml::node* c = t->get("continuous_collision")) {
      if (!c->is_boolean()) fail(at_line(source, *c) + ": physics.continuous_collision must be true or false");
      p.continuous_collision = c->as_boolean()->get();
    }
    if (p.wall_depth_rebound > 0.0f && p.wall_margin + p.wall_inset > kBox2dPolygonSkin)
      fail(at_line(source, *n) + ": physics.wall_margin + wall_inset must be at most " + fmt_num(kBox2dPolygonSkin) +
           " (Box2D's polygon skin, inside which contacts exist)");
    if (p.reset_position_noise + p.radius > 0.5f)
      fail(at_line(source, *n) + ": physics.reset_position_noise + radius must be at most 0.5 (the start must stay in its cell)");
  }

  // ---- tasks ----
  const toml::node* tasks_node = root.get("tasks");
  if (!tasks_node) fail(source + ": no [[tasks]] (expected at least one task with start = [row, col] and goal = [row, col])");
  const toml::array* tasks = tasks_node->as_array();
  if (!tasks || tasks->empty())
    fail(at_line(source, *tasks_node) + ": 'tasks' must be a non-empty array of tables ([[tasks]] with start and goal)");
  if (tasks->size() > static_cast<size_t>(kMaxTasks))
    fail(at_line(source, *tasks_node) + ": " + std::to_string(tasks->size()) + " tasks (expected at most " +
         std::to_string(kMaxTasks) + ")");
  for (size_t k = 0; k < tasks->size(); ++k) {
    const toml::table* t = (*tasks)[k].as_table();
    const std::string name = "tasks[" + std::to_string(k) + "]";
    if (!t) fail(at_line(source, (*tasks)[k]) + ": " + name + " must be a table with start and goal");
    for (auto&& [key, node] : *t)
      if (key.str() != "start" && key.str() != "goal" && key.str() != "name")
        fail(at_line(source, node) + ": unknown key '" + name + "." + std::string(key.str()) + "' (expected start, goal or name)");
    check_label(source, *t, name + ".name");
    MazeTask task;
    task.start = read_cell(source, *t, static_cast<int>(k), "start");
    task.goal = read_cell(source, *t, static_cast<int>(k), "goal");
    for (const char* field : {"start", "goal"}) {
      const MazeCell c = std::string_view(field) == "start" ? task.start : task.goal;
      const std::string where = at_line(source, *t->get(field)) + ": " + name + "." + field + " = " + cell_str(c);
      if (!m.inside(c.row, c.col))
        fail(where + " is outside the " + std::to_string(m.rows) + "x" + std::to_string(m.cols) + " grid (rows 0.." +
             std::to_string(m.rows - 1) + ", cols 0.." + std::to_string(m.cols - 1) + ")");
      if (m.is_wall(c.row, c.col)) fail(where + " is on a wall '#' (expected a free cell 'O')");
    }
    const std::vector<int> dist = maze_bfs_distances(m, task.start);
    task.path_cells = dist[static_cast<size_t>(task.goal.row) * m.cols + task.goal.col];
    if (task.path_cells < 0)
      fail(at_line(source, *t) + ": " + name + ": goal " + cell_str(task.goal) + " cannot be reached from start " +
           cell_str(task.start) + " through free cells");
    m.tasks.push_back(task);
  }
  build_wall_boxes(m);
  return m;
}

MazeModel load_maze_model(const std::string& path) {
  std::string text;
  try {
    text = io::read_text_file(path, io::kMaxConfigBytes, "maze file (a TOML file with layout and [[tasks]])");
  } catch (const io::InputFileError& e) {
    throw MazeFileError(e.what());
  }
  return parse_maze_model(text, path);
}

MazeModel maze_model_in_frame(const MazeModel& model, float frame_offset) {
  MazeModel m = model;
  m.frame_offset = frame_offset;
  build_wall_boxes(m);
  return m;
}

std::string builtin_maze_path() { return io::data_path("maze/large_maze.toml"); }

std::shared_ptr<const MazeModel> builtin_maze_model() {
  static const std::shared_ptr<const MazeModel> m = std::make_shared<const MazeModel>(load_maze_model(builtin_maze_path()));
  return m;
}

}  // namespace qmp::sim
