// Random states of the four Manipulation tasks with our observation, reward, success and expert
// action, one line each, for tools/manipulation/metaworld_check.py to recompute with Meta-World's own
// Python. Not part of the build:
//   g++ -std=c++20 -O1 -I. -o /tmp/mw_dump tools/manipulation/metaworld_dump.cpp
//       sim/manipulation/tasks.cpp kernels/rng.cpp sim/io/data_path.cpp sim/io/text_file.cpp sim/io/toml_text.cpp -ldl
//   (one command; a trailing backslash would continue the // comment)
//   /tmp/mw_dump sim/data/manipulation/tasks.toml > /tmp/states.txt
#include "sim/manipulation/tasks.hpp"
#include "kernels/rng.hpp"
#include <cstdio>
#include <algorithm>
using namespace qmp::sim::manipulation;
int main(int argc, char** argv) {
  if (argc != 2) { std::fprintf(stderr, "usage: %s tasks.toml > states.txt\n", argv[0]); return 2; }
  TaskData d = load_task_data(argv[1]);
  qmp::kernels::RngStream rng(7, 1);
  for (int ti = 0; ti < 4; ++ti) {
    Task t = static_cast<Task>(ti);
    auto cfgs = task_configs(d, t);
    for (int k = 0; k < 50; ++k) for (int rep = 0; rep < 40; ++rep) {
      const TaskConfig& c = cfgs[k];
      auto mk = [&](const float* hand, float ang, float q, float half) {
        SceneState s{};
        std::copy(hand, hand + 3, s.hand);
        s.tcp[0] = hand[0]; s.tcp[1] = hand[1]; s.tcp[2] = hand[2] - 0.045f;
        std::copy(s.tcp, s.tcp + 3, s.pad_r); std::copy(s.tcp, s.tcp + 3, s.pad_l);
        s.pad_r[1] -= half; s.pad_l[1] += half;
        door_handle_point(d, c.door_pos, ang, s.door_handle); door_link_quat(ang, s.door_quat); s.door_angle = ang;
        drawer_handle_point(d, c.drawer_pos, q, s.drawer_handle); s.drawer_quat[0] = 1; s.drawer_q = q;
        return s;
      };
      SceneState first = mk(c.hand0, c.door_angle0, c.drawer_q0, 0.044f);
      EpisodeInit e = episode_init(d, t, c, first);
      float ang = rng.uniform(-2.0f, 0.0f), q = rng.uniform(-0.16f, 0.0f);
      if (rep % 4 == 0) ang = c.door_angle0, q = c.drawer_q0;
      float hand[3];
      for (int i = 0; i < 3; ++i) hand[i] = rng.uniform(d.hand_low[i], d.hand_high[i]);
      if (rep % 2 == 1) {  // near the object of interest
        SceneState s0 = mk(hand, ang, q, 0.0f);
        const float* h = is_door_task(t) ? s0.door_handle : s0.drawer_handle;
        for (int i = 0; i < 3; ++i) hand[i] = h[i] + rng.uniform(-0.08f, 0.08f);
      }
      SceneState s = mk(hand, ang, q, rng.uniform(0.009f, 0.05f));
      float a[4] = {rng.uniform(-1.f, 1.f), rng.uniform(-1.f, 1.f), rng.uniform(-1.f, 1.f), rng.uniform(-1.5f, 1.5f)};
      float obs[25]; observation(d, t, c, s, obs);
      StepResult r = reward(d, t, c, e, s, a);
      float act[4]; expert_action(t, obs, act);
      printf("%d", ti);
      auto P = [](const float* v, int n) { for (int i = 0; i < n; ++i) printf(" %.9g", v[i]); };
      P(c.door_pos, 3); P(c.drawer_pos, 3); P(c.goal, 3); P(c.hand0, 3); printf(" %.9g %.9g", c.door_angle0, c.drawer_q0);
      P(first.tcp, 3); P(first.drawer_handle, 3); P(first.door_handle, 3);
      P(s.tcp, 3); printf(" %.9g", s.door_angle); P(a, 4); P(obs, 25); printf(" %.9g %d", r.reward, int(r.success)); P(act, 4);
      printf("\n");
    }
  }
}
