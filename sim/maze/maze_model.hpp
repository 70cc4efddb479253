// Maze Navigation: the immutable model (layout, walls, tasks, point-mass constants).
//
// A model is loaded once from a TOML file (the built-in D4RL LARGE_MAZE ships as
// sim/data/maze/large_maze.toml) and shared, read-only, by every instance and every thread.
//
// Frames. Cell (r, c) is row r (0 at the top) and column c. Like D4RL, the agent's x is the row
// coordinate and y the column coordinate, and a start or goal cell (r, c) is the point (r, c).
// Wall cell (r, c) is a box of half-size 0.5 centred at (r - frame_offset, c - frame_offset).
// frame_offset = 0.2 reproduces D4RL (the built-in file's value), whose particle body sits at
// (1.2, 1.2) while walls sit at (r + 1, c + 1); 0 centres the agent on its cells (the frame of
// the runs committed before issue 16; `env.frame=centred`).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace qmp::sim {

// Every malformed layout or task file raises this, with a one-line message naming the file,
// the line and/or cell, and what was expected.
class MazeFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// Size limits of a maze file: a grid side (a 256 x 256 grid is 65,536 cells; the expert's
// tables are tasks x cells), the number of tasks, and a name or description.
inline constexpr int kMaxGridSide = 256;
inline constexpr int kMaxTasks = 100;
inline constexpr size_t kMaxLabelChars = 200;

// Box2D's polygon skin (b2_polygonRadius): contacts exist only within it, so a soft wall's
// margin plus its inset must fit inside it.
inline constexpr float kBox2dPolygonSkin = 0.01f;

// The two frames (see the header comment).
inline constexpr float kD4rlFrameOffset = 0.2f;
inline constexpr float kCentredFrameOffset = 0.0f;

struct MazeCell {
  int row = 0;
  int col = 0;
  friend bool operator==(const MazeCell&, const MazeCell&) = default;
};

// Point-mass constants; defaults are the spec's (ENVIRONMENTS.md section 1). A file may
// override them in its [physics] table.
struct MazePhysics {
  float radius = 0.1f;              // disc radius
  float mass = 4.1887902f;          // sphere of radius 0.1 at density 1000 (D4RL's particle)
  float joint_damping = 1.0f;       // MuJoCo slide-joint damping (N s/m): Box2D damping = this / mass
  float gear = 100.0f;              // force = gear * action
  float dt = 0.01f;                 // one physics step per env step
  float max_velocity = 5.0f;        // |v| clipped per axis before each step
  float goal_radius = 0.5f;         // terminal success when distance <= this
  int max_episode_steps = 600;      // truncation (time-out)
  float reset_position_noise = 0.1f;  // start + U(-noise, noise) per axis (0 = none)
  float reset_velocity_noise = 0.1f;  // velocity = noise * N(0, 1) per axis (0 = none)
  int velocity_iterations = 8;      // Box2D solver iterations
  int position_iterations = 3;
  // Box2D time-of-impact sub-stepping against walls. Off: a disc may sink up to one step's
  // travel (<= 0.075) into a wall before the contact pushes it out; it can never tunnel.
  // Effective only on rigid walls (wall_depth_rebound = 0): a soft wall's contact is off until
  // the margin, where Box2D's time of impact would have stopped the disc (D4RL sinks too).
  bool continuous_collision = false;
  // Walls (docs/ENVIRONMENTS.md "Walls against D4RL"). The code's defaults are Box2D's own
  // contact (no bounce, the disc rests 5-10 mm proud of the wall on Box2D's polygon skin), the
  // walls of the runs before issue 16; the built-in file sets the values fitted to D4RL's
  // MuJoCo soft contact. With wall_depth_rebound > 0 a contact acts only while the gap is
  // below wall_margin, and its rebound speed is
  //   wall_restitution * arrival speed + wall_depth_rebound * (wall_margin - gap),
  // the gap taken at the start of the step after the disc arrives.
  float wall_restitution = 0.0f;       // rebound per arrival speed (Box2D restitution)
  float restitution_threshold = 1.0f;  // no bounce below this approach speed (m/s)
  float wall_inset = 0.0f;             // Box2D's box shrunk by this, so its skin ends nearer the wall (m)
  float wall_margin = 0.0f;            // contact acts below this gap (m); only with wall_depth_rebound
  float wall_depth_rebound = 0.0f;     // rebound speed per metre of arrival depth past the margin (1/s)
};

struct MazeTask {
  MazeCell start, goal;
  int path_cells = 0;  // length (in cells) of the shortest 4-connected path start -> goal
};

// An axis-aligned wall rectangle in the agent's frame (merged from wall cells).
struct MazeWallBox {
  float cx, cy;  // centre
  float hx, hy;  // half extents
};

struct MazeModel {
  std::string source;                  // file the model was loaded from (for messages)
  int rows = 0, cols = 0;
  std::vector<uint8_t> wall;           // (rows x cols) row-major, 1 = wall
  float frame_offset = 0.0f;           // see the header comment
  MazePhysics physics;
  std::vector<MazeTask> tasks;         // (n_task)
  // Wall cells merged into maximal row runs stacked over equal rows, plus a frame around the
  // grid so that a layout without a border still encloses the agent.
  std::vector<MazeWallBox> boxes;      // (n_box)

  int n_task() const { return static_cast<int>(tasks.size()); }
  bool inside(int r, int c) const { return r >= 0 && r < rows && c >= 0 && c < cols; }
  // Outside the grid counts as wall.
  bool is_wall(int r, int c) const { return !inside(r, c) || wall[static_cast<size_t>(r) * cols + c] != 0; }
  // The cell whose square contains the agent point (x, y).
  MazeCell cell_of(float x, float y) const;
};

// Parses a layout + task file. `source` names it in messages. Throws MazeFileError.
MazeModel parse_maze_model(std::string_view toml_text, const std::string& source);
// Reads and parses a file. Throws MazeFileError (also when the file cannot be read).
MazeModel load_maze_model(const std::string& path);
// The built-in D4RL LARGE_MAZE with the spec's 10 tasks, loaded once per process.
std::shared_ptr<const MazeModel> builtin_maze_model();
// The same model with its walls in another frame (kD4rlFrameOffset or kCentredFrameOffset).
MazeModel maze_model_in_frame(const MazeModel& model, float frame_offset);
std::string builtin_maze_path();

// BFS distances (in cells) from `from` over free cells: (rows x cols), -1 where unreachable.
std::vector<int> maze_bfs_distances(const MazeModel& model, MazeCell from);

}  // namespace qmp::sim
