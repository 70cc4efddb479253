#include "sim/maze/maze_env.hpp"

#include <box2d/box2d.h>
#include <omp.h>

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "kernels/profile.hpp"

namespace qmp::sim {

namespace {

// Collision categories: discs touch walls only, never each other (instances share a world).
constexpr uint16_t kWallCategory = 0x0001;
constexpr uint16_t kDiscCategory = 0x0002;

static_assert(kBox2dPolygonSkin == b2_polygonRadius, "the loader checks soft walls against Box2D's skin");

inline float clip(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }
// Actions: NaN becomes 0 so that a bad action can never put NaN into a Box2D broad-phase tree.
inline float clip_action(float a) { return a != a ? 0.0f : clip(a, -1.0f, 1.0f); }

// ---- the stages of one shard's step (free functions over the shard's slice) ----

// Stage 1: clip velocity, apply force = gear * clip(action).
void apply_controls(b2Body* const* body, const float* actions, int count, const MazePhysics& p) {
  const float vmax = p.max_velocity;
  for (int k = 0; k < count; ++k) {
    b2Body* b = body[k];
    const b2Vec2 v = b->GetLinearVelocity();
    b->SetLinearVelocity(b2Vec2(clip(v.x, -vmax, vmax), clip(v.y, -vmax, vmax)));
    b->ApplyForceToCenter(b2Vec2(p.gear * clip_action(actions[2 * k]), p.gear * clip_action(actions[2 * k + 1])), true);
  }
}

// Stage 3: obs = [x, y, vx, vy], reward = exp(-d) - 1, terminated = success = (d <= goal_radius).
void observe(float* obs, float* reward, uint8_t* terminated, uint8_t* success, b2Body* const* body,
             const float* goal_x, const float* goal_y, int count, float goal_radius) {
  for (int k = 0; k < count; ++k) {
    const b2Vec2 p = body[k]->GetPosition();
    const b2Vec2 v = body[k]->GetLinearVelocity();
    float* o = obs + kMazeObsDim * k;
    o[0] = p.x;
    o[1] = p.y;
    o[2] = v.x;
    o[3] = v.y;
    const float dx = p.x - goal_x[k], dy = p.y - goal_y[k];
    const float d = std::sqrt(dx * dx + dy * dy);
    reward[k] = std::exp(-d) - 1.0f;
    const uint8_t done = d <= goal_radius;
    terminated[k] = done;
    success[k] = done;
  }
}

// D4RL's walls are MuJoCo soft contacts: a contact acts below a margin, and the disc rebounds
// at a speed that grows with how deep its arrival step took it past the margin (the contact's
// spring). Box2D's contact is rigid, so the fitted law (MazePhysics, the built-in file) is
// set per contact and step as its restitution, and the contact is off above the margin.
class SoftWallContact final : public b2ContactListener {
 public:
  explicit SoftWallContact(const MazePhysics& p) : p_(p) {}

  void PreSolve(b2Contact* contact, const b2Manifold* /*old*/) override {
    b2WorldManifold wm;
    contact->GetWorldManifold(&wm);
    // The normal points from A to B; the disc is the only dynamic body, the wall the static one.
    const bool disc_is_a = contact->GetFixtureA()->GetBody()->GetType() == b2_dynamicBody;
    const b2Fixture* wall = disc_is_a ? contact->GetFixtureB() : contact->GetFixtureA();
    const b2Body* disc = disc_is_a ? contact->GetFixtureA()->GetBody() : contact->GetFixtureB()->GetBody();
    // Box2D's separation is measured to the skin around the inset box; the gap to the wall face.
    const float gap = wm.separations[0] + wall->GetShape()->m_radius - p_.wall_inset;
    if (gap > p_.wall_margin) {
      contact->SetEnabled(false);  // Box2D re-enables every contact at each step
      return;
    }
    const float toward_b = b2Dot(disc->GetLinearVelocity(), wm.normal);
    const float approach = disc_is_a ? toward_b : -toward_b;
    // A contact keeps its restitution from step to step: set it on every step. Resting or
    // leaving (a push against the wall, a slide), no bounce: the disc rests in the margin.
    if (approach <= 0.0f) {
      contact->SetRestitution(0.0f);
      return;
    }
    const float rebound = p_.wall_restitution * approach + p_.wall_depth_rebound * (p_.wall_margin - gap);
    contact->SetRestitution(std::min(rebound / approach, 1.0f));
  }

 private:
  MazePhysics p_;
};

}  // namespace

MazeWorld make_maze_world(const MazeModel& model, int count, std::vector<b2Body*>& bodies) {
  MazeWorld out;
  if (model.physics.wall_depth_rebound > 0.0f) out.walls = std::make_unique<SoftWallContact>(model.physics);
  out.world = std::make_unique<b2World>(b2Vec2(0.0f, 0.0f));  // top-down: no gravity
  b2World* world = out.world.get();
  if (out.walls) world->SetContactListener(out.walls.get());
  // Sleeping would only save work for discs at rest, and every disc gets a force each step.
  world->SetAllowSleeping(false);
  // The fastest disc moves 0.075 per step, less than its radius and far less than a wall's
  // thickness, so discrete collision cannot tunnel; continuous collision only limits how far
  // a disc sinks into a wall in the step it arrives.
  world->SetContinuousPhysics(model.physics.continuous_collision);

  b2BodyDef wall_def;
  wall_def.type = b2_staticBody;
  b2Body* walls = world->CreateBody(&wall_def);
  for (const MazeWallBox& w : model.boxes) {
    // Box2D keeps a disc up to one polygon skin (0.01) proud of a box: the inset moves the
    // skin's outer face nearer the wall, to where D4RL's disc rests.
    const float inset = model.physics.wall_inset;
    b2PolygonShape box;
    box.SetAsBox(w.hx - inset, w.hy - inset, b2Vec2(w.cx, w.cy), 0.0f);
    b2FixtureDef fd;
    fd.shape = &box;
    fd.friction = 0.0f;  // D4RL's contacts are frictionless (condim 1)
    fd.restitution = model.physics.wall_restitution;  // ... but they bounce (soft contact)
    fd.restitutionThreshold = model.physics.restitution_threshold;
    fd.filter.categoryBits = kWallCategory;
    fd.filter.maskBits = kDiscCategory;
    walls->CreateFixture(&fd);
  }

  // Discs start on the first free cell; the env's reset places them.
  b2Vec2 p0(0.0f, 0.0f);
  for (int r = 0, found = 0; r < model.rows && !found; ++r)
    for (int c = 0; c < model.cols && !found; ++c)
      if (!model.is_wall(r, c)) { p0.Set(r - model.frame_offset, c - model.frame_offset); found = 1; }
  const MazePhysics& p = model.physics;
  b2CircleShape disc;
  disc.m_radius = p.radius;
  b2FixtureDef fd;
  fd.shape = &disc;
  fd.density = 0.0f;  // the mass is set directly below
  fd.friction = 0.0f;
  fd.restitution = 0.0f;  // Box2D mixes restitutions by max: the walls' value applies
  fd.restitutionThreshold = model.physics.restitution_threshold;  // ... and thresholds by min
  fd.filter.categoryBits = kDiscCategory;
  fd.filter.maskBits = kWallCategory;
  b2BodyDef bd;
  bd.type = b2_dynamicBody;
  bd.position = p0;
  bd.fixedRotation = true;  // slide joints only: the point mass never rotates
  bd.allowSleep = false;
  // MuJoCo joint damping b gives m dv/dt = -b v; Box2D's linear damping c gives dv/dt = -c v,
  // both integrated implicitly (v /= 1 + dt c), so c = b / m.
  bd.linearDamping = p.joint_damping / p.mass;
  for (int k = 0; k < count; ++k) {
    b2Body* b = world->CreateBody(&bd);
    b->CreateFixture(&fd);
    b2MassData md;
    md.mass = p.mass;
    md.center.SetZero();
    md.I = 0.0f;
    b->SetMassData(&md);
    bodies.push_back(b);
  }
  return out;
}

std::vector<std::pair<int, int>> maze_shard_ranges(int n_env, int shard_size) {
  int n_shard = 1;
  if (shard_size > 0) {
    n_shard = (n_env + shard_size - 1) / shard_size;
    n_shard = std::max(n_shard, std::min(n_env, 4));
  }
  std::vector<std::pair<int, int>> ranges;
  const int base = n_env / n_shard, rem = n_env % n_shard;
  for (int s = 0, first = 0; s < n_shard; ++s) {
    const int count = base + (s < rem ? 1 : 0);
    ranges.emplace_back(first, count);
    first += count;
  }
  return ranges;
}

MazeEnv::MazeEnv(std::shared_ptr<const MazeModel> model, std::vector<int> task_of_instance, uint64_t seed, int shard_size)
    : BatchEnv(BatchSpec{"maze", kMazeObsDim, kMazeActDim, model ? model->n_task() : 0,
                         model ? model->physics.max_episode_steps : 0},
               std::move(task_of_instance), seed),
      model_(std::move(model)) {
  std::vector<std::string> names;  // cells as (row, col) of the layout
  for (const MazeTask& t : model_->tasks)
    names.push_back(fmt::format("({},{}) -> ({},{})", t.start.row, t.start.col, t.goal.row, t.goal.col));
  describe(std::move(names));
  const int n = n_env();
  body_.reserve(n);
  for (const auto& [first, count] : maze_shard_ranges(n, shard_size)) {
    MazeShard s;
    s.first = first;
    s.count = count;
    s.world = make_maze_world(*model_, count, body_);
    shards_.push_back(std::move(s));
  }
  goal_x_.resize(n);
  goal_y_.resize(n);
  start_x_.resize(n);
  start_y_.resize(n);
  for (int i = 0; i < n; ++i) {
    const MazeTask& t = model_->tasks[task_[i]];
    goal_x_[i] = static_cast<float>(t.goal.row);
    goal_y_[i] = static_cast<float>(t.goal.col);
    start_x_[i] = static_cast<float>(t.start.row);
    start_y_[i] = static_cast<float>(t.start.col);
  }
}

MazeEnv::~MazeEnv() = default;

void MazeEnv::step_shard(const MazeShard& s, const float* actions) {
  const MazePhysics& p = model_->physics;
  const int i0 = s.first;
  apply_controls(body_.data() + i0, actions + static_cast<size_t>(kMazeActDim) * i0, s.count, p);
  s.world.world->Step(p.dt, p.velocity_iterations, p.position_iterations);
  observe(obs_.data() + static_cast<size_t>(kMazeObsDim) * i0, reward_.data() + i0, terminated_.data() + i0,
          success_.data() + i0, body_.data() + i0, goal_x_.data() + i0, goal_y_.data() + i0, s.count, p.goal_radius);
}

void MazeEnv::physics_step(const float* actions) {
  const int n_shard = static_cast<int>(shards_.size());
  const int threads = std::min(step_threads(), n_shard);
  if (threads <= 1) {
    for (int s = 0; s < n_shard; ++s) step_shard(shards_[s], actions);
    return;
  }
  // A shard is stepped by the same code whichever thread runs it: results do not depend on
  // the schedule.
  const kernels::profile::Region region("maze.step");
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int s = 0; s < n_shard; ++s) {
    const kernels::profile::ThreadWork work;
    step_shard(shards_[s], actions);
  }
}

void MazeEnv::reset_instances(std::span<const uint8_t> mask) {
  const MazePhysics& p = model_->physics;
  const int n = n_env();
  for (int i = 0; i < n; ++i) {
    if (!mask[i]) continue;
    // One Philox block per reset: two uniforms for position, two words for a normal pair.
    const kernels::Philox4x32Block b = rng(i).block();
    const float ux = 2.0f * kernels::u32_to_unit(b.w[0]) - 1.0f;
    const float uy = 2.0f * kernels::u32_to_unit(b.w[1]) - 1.0f;
    float zx, zy;
    kernels::box_muller(b.w[2], b.w[3], zx, zy);
    set_instance_state(i, start_x_[i] + p.reset_position_noise * ux, start_y_[i] + p.reset_position_noise * uy,
                       p.reset_velocity_noise * zx, p.reset_velocity_noise * zy);
  }
}

void MazeEnv::set_instance_state(int i, float x, float y, float vx, float vy) {
  if (i < 0 || i >= n_env())
    throw std::out_of_range("MazeEnv::set_instance_state: instance " + std::to_string(i) + " outside 0.." +
                            std::to_string(n_env() - 1));
  b2Body* b = body_[i];
  b->SetTransform(b2Vec2(x, y), 0.0f);
  b->SetLinearVelocity(b2Vec2(vx, vy));
  float* o = obs_col(i);
  const b2Vec2 pos = b->GetPosition();
  o[0] = pos.x;
  o[1] = pos.y;
  o[2] = vx;
  o[3] = vy;
}

uint64_t MazeEnv::state_hash() const {
  uint64_t h = 1469598103934665603ull;
  auto mix = [&h](float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    for (int k = 0; k < 4; ++k) {
      h ^= (u >> (8 * k)) & 0xFFu;
      h *= 1099511628211ull;
    }
  };
  for (const b2Body* b : body_) {
    mix(b->GetPosition().x);
    mix(b->GetPosition().y);
    mix(b->GetLinearVelocity().x);
    mix(b->GetLinearVelocity().y);
  }
  return h;
}

// ---- scripted expert ----

namespace {

class MazeExpert final : public BatchPolicy {
 public:
  explicit MazeExpert(std::shared_ptr<const MazeModel> model) : model_(std::move(model)), m_(*model_) {
    // target_[task][cell] = the point to steer to from that cell (agent frame).
    const MazeModel& m = m_;
    const size_t n_cell = static_cast<size_t>(m.rows) * m.cols;
    target_x_.assign(m.n_task() * n_cell, 0.0f);
    target_y_.assign(m.n_task() * n_cell, 0.0f);
    constexpr int dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
    for (int t = 0; t < m.n_task(); ++t) {
      const MazeCell g = m.tasks[t].goal;
      const std::vector<int> dist = maze_bfs_distances(m, g);
      for (int r = 0; r < m.rows; ++r)
        for (int c = 0; c < m.cols; ++c) {
          const size_t cell = static_cast<size_t>(r) * m.cols + c;
          float tx = static_cast<float>(g.row), ty = static_cast<float>(g.col);  // goal cell / unknown: the goal
          const int d = dist[cell];
          if (d > 1) {
            for (int k = 0; k < 4; ++k) {
              const int rn = r + dr[k], cn = c + dc[k];
              if (m.inside(rn, cn) && dist[static_cast<size_t>(rn) * m.cols + cn] == d - 1) {
                tx = rn - m.frame_offset;
                ty = cn - m.frame_offset;
                break;
              }
            }
          }
          target_x_[t * n_cell + cell] = tx;
          target_y_[t * n_cell + cell] = ty;
        }
    }
  }

  void act(const BatchEnv& env, float* actions) override {
    const size_t n_cell = static_cast<size_t>(m_.rows) * m_.cols;
    const std::span<const int> task = env.task_ids();
    const float* obs = env.obs();
    for (int i = 0; i < env.n_env(); ++i) {
      const float* o = obs + kMazeObsDim * static_cast<size_t>(i);
      MazeCell c = m_.cell_of(o[0], o[1]);
      c.row = std::clamp(c.row, 0, m_.rows - 1);
      c.col = std::clamp(c.col, 0, m_.cols - 1);
      const size_t k = task[i] * n_cell + static_cast<size_t>(c.row) * m_.cols + c.col;
      actions[2 * i] = clip(kKp * (target_x_[k] - o[0]) - kKd * o[2], -1.0f, 1.0f);
      actions[2 * i + 1] = clip(kKp * (target_y_[k] - o[1]) - kKd * o[3], -1.0f, 1.0f);
    }
  }

 private:
  // Saturated PD: the cruise speed kp * e / kd exceeds the velocity clip one cell out, and the
  // brake (-kd * 5 = -2.5) saturates at a corner entered at full speed.
  static constexpr float kKp = 3.0f;
  static constexpr float kKd = 0.5f;
  std::shared_ptr<const MazeModel> model_;  // keeps the model alive beyond the env
  const MazeModel& m_;
  std::vector<float> target_x_, target_y_;  // (n_task x rows x cols)
};

int parse_int_option(const std::string& key, const std::string& value, int lo, int hi) {
  int v = 0;
  const char* b = value.data();
  const char* e = b + value.size();
  auto [ptr, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || ptr != e || v < lo || v > hi)
    throw std::invalid_argument("env." + key + " = '" + value + "': expected an integer in [" + std::to_string(lo) + ", " +
                                std::to_string(hi) + "]");
  return v;
}

}  // namespace

std::unique_ptr<BatchPolicy> make_maze_expert(const MazeEnv& env) { return std::make_unique<MazeExpert>(env.model_ptr()); }

EnvFamily maze_family() {
  EnvFamily f;
  f.name = "maze";
  f.description = "Maze Navigation (D4RL LARGE_MAZE point mass on Box2D 2.4, 10 tasks)";
  f.make = [](int n_env, uint64_t seed, const EnvOptions& options) -> std::unique_ptr<BatchEnv> {
    std::shared_ptr<const MazeModel> model;
    int shard_size = kMazeDefaultShardSize;
    std::string frame;  // empty: the file's frame_offset
    for (const auto& [key, value] : options) {
      if (key == "maze") {
        model = std::make_shared<const MazeModel>(load_maze_model(value));
      } else if (key == "frame") {
        if (value != "d4rl" && value != "centred")
          throw std::invalid_argument("env.frame = '" + value +
                                      "': expected d4rl (walls at (r + 1, c + 1) in D4RL's frame, the default) or "
                                      "centred (the agent centred on its cells, the frame of runs before issue 16)");
        frame = value;
      } else if (key == "shard_size") {
        shard_size = parse_int_option(key, value, 0, 1 << 20);
      } else {
        throw std::invalid_argument("unknown env option 'env." + key + "' for env 'maze' (expected env.maze=PATH, env.frame=d4rl|centred or env.shard_size=N)");
      }
    }
    if (!model) model = builtin_maze_model();
    if (!frame.empty())
      model = std::make_shared<const MazeModel>(
          maze_model_in_frame(*model, frame == "d4rl" ? kD4rlFrameOffset : kCentredFrameOffset));
    if (n_env < 1) throw std::invalid_argument("maze: n_env must be at least 1, got " + std::to_string(n_env));
    auto tasks = round_robin_tasks(n_env, model->n_task());
    return std::make_unique<MazeEnv>(std::move(model), std::move(tasks), seed, shard_size);
  };
  f.make_expert = [](const BatchEnv& env) -> std::unique_ptr<BatchPolicy> {
    const auto* maze = dynamic_cast<const MazeEnv*>(&env);
    if (!maze) throw std::invalid_argument("maze expert: env '" + env.spec().name + "' is not a maze env");
    return make_maze_expert(*maze);
  };
  return f;
}

}  // namespace qmp::sim
