// Meta-World's own door scene (sawyer_door_pull.xml, with its Sawyer arm, mocap weld and mesh
// handle) in MuJoCo 2.2, driven as Meta-World's env drives it (mocap += clip(a) / 100 inside the
// hand box, fingers ctrl [a3, -a3], frame skip 5, the hand reset of 50 steps before the door is
// placed), with the door-open policy as Meta-World wrote it (--rule 0) or with qmp's added rise
// rule (--rule 1, sim/manipulation/tasks.cpp). It answers whether a door-open failure comes from
// our scene and engine or from the layout: door x in [xlo, xhi], y in [0.85, 0.95].
// Not part of the build (it needs Meta-World's assets, not in this repository):
//   git --git-dir=METAWORLD.git archive HEAD metaworld/assets | tar x -C /tmp/mw
//   g++ -std=c++20 -O2 tools/manipulation/metaworld_door_open.cpp -lmujoco -o /tmp/mw_door
//   /tmp/mw_door /tmp/mw/metaworld/assets/sawyer_xyz/sawyer_door_pull.xml -0.1 0 0   # authors' layout
// Measured 2026-12-17 (Meta-World at 7ea2b501, MuJoCo 2.2.2), 50 doors: x in [0, 0.1] 50/50
// with either rule; x in [-0.1, 0] 25/50 as written, 50/50 with the rule (final angle -1.77
// mean, -1.83 to -1.70).
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

namespace {

struct Scene {
  mjModel* m;
  mjData* d;
  int mocap, hand, door, handle, door_qpos, door_dof;
};

void set_mocap_quat(const Scene& s) {  // fingers down, as set_xyz_action does every step
  const double q[4] = {1, 0, 1, 0};
  std::copy(q, q + 4, s.d->mocap_quat + 4 * s.mocap);
}

void simulate(const Scene& s, double grab) {
  s.d->ctrl[0] = grab;
  s.d->ctrl[1] = -grab;
  for (int k = 0; k < 5; ++k) mj_step(s.m, s.d);
}

// SawyerDoorEnvV3.reset_model: the hand to its start with the door where it was, then the door
// placed and shut. gymnasium's reset runs it twice, the second time after mj_resetData.
void reset(const Scene& s, const double door_pos[3]) {
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 1) mj_resetData(s.m, s.d);
    for (int k = 0; k < 50; ++k) {
      const double start[3] = {0.0, 0.6, 0.2};
      std::copy(start, start + 3, s.d->mocap_pos + 3 * s.mocap);
      set_mocap_quat(s);
      simulate(s, -1.0);
    }
    std::copy(door_pos, door_pos + 3, s.m->body_pos + 3 * s.door);
    s.d->qpos[s.door_qpos] = 0;
    s.d->qvel[s.door_dof] = 0;
    mj_forward(s.m, s.d);
  }
}

// sawyer_door_open_v2_policy.py's waypoint, with qmp's rule first when rule is set.
void door_open_target(const double hand[3], const double handle[3], bool rule, double want[3]) {
  const double door[3] = {handle[0] - 0.05, handle[1], handle[2]};
  if (rule && hand[0] < door[0] && hand[1] < door[1] - 0.03 && hand[2] < door[2] + 0.15) {
    want[0] = hand[0], want[1] = hand[1], want[2] = door[2] + 0.2;
  } else if (std::hypot(hand[0] - door[0], hand[1] - door[1]) > 0.12) {
    want[0] = door[0] + 0.06, want[1] = door[1] + 0.02, want[2] = door[2] + 0.2;
  } else if (std::abs(hand[2] - door[2]) > 0.04) {
    want[0] = door[0] + 0.06, want[1] = door[1] + 0.02, want[2] = door[2];
  } else {
    std::copy(door, door + 3, want);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s sawyer_door_pull.xml xlo xhi rule(0|1) [episodes=50]\n", argv[0]);
    return 2;
  }
  const double xlo = std::atof(argv[2]), xhi = std::atof(argv[3]);
  const bool rule = std::atoi(argv[4]) != 0;
  const int episodes = argc > 5 ? std::atoi(argv[5]) : 50;
  char error[1000];
  mjModel* m = mj_loadXML(argv[1], nullptr, error, sizeof error);
  if (!m) {
    std::fprintf(stderr, "%s: %s\n", argv[1], error);
    return 1;
  }
  // SawyerMocapBase.reset_mocap_welds, run once at construction.
  for (int e = 0; e < m->neq; ++e)
    if (m->eq_type[e] == mjEQ_WELD) {
      const double weld[mjNEQDATA] = {0, 0, 0, 0, 0, 0, -1, 0, 0, 0, 5};
      std::copy(weld, weld + mjNEQDATA, m->eq_data + mjNEQDATA * e);
    }
  const int joint = mj_name2id(m, mjOBJ_JOINT, "doorjoint");
  const Scene s{m,
                mj_makeData(m),
                m->body_mocapid[mj_name2id(m, mjOBJ_BODY, "mocap")],
                mj_name2id(m, mjOBJ_BODY, "hand"),
                mj_name2id(m, mjOBJ_BODY, "door"),
                mj_name2id(m, mjOBJ_GEOM, "handle"),
                m->jnt_qposadr[joint],
                m->jnt_dofadr[joint]};
  const double hand_lo[3] = {-0.5, 0.40, 0.05}, hand_hi[3] = {0.5, 1.0, 0.5};
  std::mt19937_64 rng(123);
  std::uniform_real_distribution<double> ux(xlo, xhi), uy(0.85, 0.95);
  int successes = 0;
  double angle_sum = 0;
  for (int ep = 0; ep < episodes; ++ep) {
    const double door_pos[3] = {ux(rng), uy(rng), 0.15};
    const double goal_x = door_pos[0] - 0.3;
    reset(s, door_pos);
    bool success = false;
    for (int t = 0; t < 500; ++t) {
      const double* hand = s.d->xpos + 3 * s.hand;
      const double* handle = s.d->geom_xpos + 3 * s.handle;
      double want[3];
      door_open_target(hand, handle, rule, want);
      for (int i = 0; i < 3; ++i) {
        const double a = std::clamp(25.0 * (want[i] - hand[i]), -1.0, 1.0);
        double& p = s.d->mocap_pos[3 * s.mocap + i];
        p = std::clamp(p + 0.01 * a, hand_lo[i], hand_hi[i]);
      }
      set_mocap_quat(s);
      simulate(s, 1.0);
      mj_forward(s.m, s.d);
      success |= std::abs(s.d->geom_xpos[3 * s.handle] - goal_x) <= 0.08;
    }
    successes += success;
    angle_sum += s.d->qpos[s.door_qpos];
    std::printf("door (%.3f, %.3f): success %d, final angle %.3f\n", door_pos[0], door_pos[1], int(success),
                s.d->qpos[s.door_qpos]);
  }
  std::printf("door x in [%g, %g], rule %d: success %d / %d, mean final angle %.3f\n", xlo, xhi, int(rule), successes,
              episodes, angle_sum / episodes);
  mj_deleteData(s.d);
  mj_deleteModel(m);
  return 0;
}
