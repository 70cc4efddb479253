#include "sim/manipulation/expert_mujoco.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>

#include "sim/io/data_path.hpp"
#include "sim/mjcf/mjcf.hpp"

namespace qmp::sim::manipulation {

double ExpertOutcome::success_rate() const {
  return success.empty() ? 0.0 : std::accumulate(success.begin(), success.end(), 0.0) / double(success.size());
}

namespace {

struct MjDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};

std::string scene_path(const ManipulationConfig& cfg) {
  return cfg.model_path.empty() ? io::data_path("models/door_drawer.xml") : cfg.model_path;
}

// MuJoCo's id of a named element; the error names the file and the element.
int mj_id(const mjModel* m, mjtObj type, const char* name, const std::string& path) {
  const int id = mj_name2id(m, type, name);
  if (id < 0) throw std::invalid_argument(path + ": MuJoCo finds no '" + std::string(name) + "'");
  return id;
}

}  // namespace

ExpertOutcomes run_expert_mujoco(const ManipulationConfig& cfg, int episodes_per_task) {
  const std::string path = scene_path(cfg);
  char err[1000] = "";
  std::unique_ptr<mjModel, MjDeleter> m(mj_loadXML(path.c_str(), nullptr, err, sizeof(err)));
  if (!m) throw std::invalid_argument(path + ": MuJoCo refuses the file: " + err);
  std::unique_ptr<mjData, MjDeleter> d(mj_makeData(m.get()));
  const kernels::ArticulatedModel ours = mjcf::load_mjcf_file(path);
  const float sag = gravity_sag(ours, path);
  const TaskData tasks = load_task_data(cfg.tasks_path.empty() ? io::data_path("manipulation/tasks.toml") : cfg.tasks_path);

  auto qadr = [&](const char* name) { return m->jnt_qposadr[mj_id(m.get(), mjOBJ_JOINT, name, path)]; };
  auto act = [&](const char* name) { return mj_id(m.get(), mjOBJ_ACTUATOR, name, path); };
  auto site = [&](const char* name) { return mj_id(m.get(), mjOBJ_SITE, name, path); };
  const int q_x = qadr("hand_x"), q_y = qadr("hand_y"), q_z = qadr("hand_z"), q_r = qadr("finger_r"),
            q_l = qadr("finger_l"), q_door = qadr("door_hinge"), q_drawer = qadr("drawer_slide");
  const int a_x = act("hand_x"), a_y = act("hand_y"), a_z = act("hand_z"), a_r = act("finger_r"), a_l = act("finger_l");
  const int s_hand = site("hand"), s_tcp = site("tcp_base"), s_pr = site("pad_r_site"), s_pl = site("pad_l_site");
  const int b_door = mj_id(m.get(), mjOBJ_BODY, "door", path), b_drawer = mj_id(m.get(), mjOBJ_BODY, "drawer", path);
  const mjtNum door0[3] = {m->body_pos[3 * b_door], m->body_pos[3 * b_door + 1], m->body_pos[3 * b_door + 2]};
  const mjtNum drawer0[3] = {m->body_pos[3 * b_drawer], m->body_pos[3 * b_drawer + 1], m->body_pos[3 * b_drawer + 2]};

  const TaskConfig* current = nullptr;
  auto state = [&]() {
    SceneState s{};
    for (int k = 0; k < 3; ++k) {
      s.hand[k] = float(d->site_xpos[3 * s_hand + k]);
      s.tcp[k] = float(d->site_xpos[3 * s_tcp + k]);
      s.pad_r[k] = float(d->site_xpos[3 * s_pr + k]);
      s.pad_l[k] = float(d->site_xpos[3 * s_pl + k]);
    }
    s.tcp[1] += 0.5f * float(d->qpos[q_r] + d->qpos[q_l]);
    s.door_angle = float(d->qpos[q_door]);
    s.drawer_q = float(d->qpos[q_drawer]);
    door_handle_point(tasks, current->door_pos, s.door_angle, s.door_handle);
    door_link_quat(s.door_angle, s.door_quat);
    drawer_handle_point(tasks, current->drawer_pos, s.drawer_q, s.drawer_handle);
    s.drawer_quat[0] = 1.0f;
    return s;
  };

  ExpertOutcomes out;
  for (int t = 0; t < kTasks; ++t) {
    const Task task = static_cast<Task>(t);
    const std::vector<TaskConfig> configs = task_configs(tasks, task);
    for (int e = 0; e < episodes_per_task; ++e) {
      const TaskConfig& c = configs[e % configs.size()];
      current = &c;
      for (int k = 0; k < 3; ++k) {
        m->body_pos[3 * b_door + k] = c.door_pos[k];
        m->body_pos[3 * b_drawer + k] = c.drawer_pos[k];
      }
      mj_resetData(m.get(), d.get());
      d->qpos[q_x] = c.hand0[0];
      d->qpos[q_y] = c.hand0[1];
      d->qpos[q_z] = c.hand0[2];
      d->qpos[q_door] = c.door_angle0;
      d->qpos[q_drawer] = c.drawer_q0;
      mj_forward(m.get(), d.get());
      SceneState s = state();
      const EpisodeInit init = episode_init(tasks, task, c, s);
      std::array<float, 3> target = {c.hand0[0], c.hand0[1], c.hand0[2]};
      float obs[kObsDim], a[kActDim];
      bool ok = false;
      float final_joint = 0;
      for (int step = 0; step < cfg.max_episode_steps; ++step) {
        observation(tasks, task, c, s, obs);
        expert_action(task, obs, a);
        for (float& x : a) x = std::clamp(x, -1.0f, 1.0f);
        advance_target(cfg, target, a);
        d->ctrl[a_x] = target[0];
        d->ctrl[a_y] = target[1];
        d->ctrl[a_z] = target[2] + sag;
        d->ctrl[a_r] = a[3];
        d->ctrl[a_l] = -a[3];
        for (int k = 0; k < cfg.frame_skip; ++k) mj_step(m.get(), d.get());
        mj_kinematics(m.get(), d.get());
        s = state();
        ok |= reward(tasks, task, c, init, s, a).success;
        if (step == cfg.max_episode_steps - 2) final_joint = is_door_task(task) ? s.door_angle : s.drawer_q;
      }
      out[t].success.push_back(ok);
      out[t].final_joint.push_back(final_joint);
    }
  }
  // Leave the model as loaded (the caller's copy is ours, but be tidy).
  for (int k = 0; k < 3; ++k) {
    m->body_pos[3 * b_door + k] = door0[k];
    m->body_pos[3 * b_drawer + k] = drawer0[k];
  }
  return out;
}

ExpertOutcomes run_expert_ours(const ManipulationConfig& cfg, int episodes_per_task, int threads) {
  // Instance r of a task starts at configuration r: one episode per instance covers 0..n-1.
  ManipulationEnv env(cfg, round_robin_tasks(kTasks * episodes_per_task, kTasks), 1);
  env.set_threads(threads);
  auto expert = make_manipulation_expert(env);
  env.reset_all();
  const int n = env.n_env();
  std::vector<float> a(size_t(kActDim) * n), last(n, 0.0f);
  std::vector<uint8_t> ok(n, 0);
  for (int step = 0; step < cfg.max_episode_steps; ++step) {
    expert->act(env, a.data());
    env.step(a.data());
    for (int i = 0; i < n; ++i) {
      ok[i] |= env.success()[i];
      // The last step auto-resets the instance, so "final" is the state after step 499 of 500,
      // in both engines.
      const Task t = static_cast<Task>(env.task_ids()[i]);
      if (step == cfg.max_episode_steps - 2) {
        const SceneState s = env.scene_state(i);
        last[i] = is_door_task(t) ? s.door_angle : s.drawer_q;
      }
    }
  }
  ExpertOutcomes out;
  for (int i = 0; i < n; ++i) {
    const int t = env.task_ids()[i];
    out[t].success.push_back(ok[i]);
    out[t].final_joint.push_back(last[i]);
  }
  return out;
}

}  // namespace qmp::sim::manipulation
