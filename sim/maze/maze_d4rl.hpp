// D4RL's maze2d in MuJoCo, as data: the point_maze() MJCF of d4rl/pointmaze/maze_model.py for
// one of our layouts, and the rules its env applies around mj_step. Shared by the MuJoCo peer
// benchmark (bench/sim/maze_mujoco.cpp) and the comparison test
// (tests/sim/maze/maze_d4rl_mujoco_test.cpp); it needs no MuJoCo itself.
//
// D4RL's frame: the particle body sits at (1.2, 1.2) and wall cell (r, c) at (r + 1, c + 1), so in
// qpos (D4RL's observation) wall (r, c) is centred at (r - 0.2, c - 0.2): our frame_offset 0.2,
// and qpos equals our agent position.
#pragma once

#include <string>

#include "sim/maze/maze_model.hpp"

namespace qmp::sim::d4rl {

// D4RL's clip_velocity(): qvel clipped to [-5, 5] per axis before each mj_step.
inline constexpr double kMaxVelocity = 5.0;

inline std::string maze_xml(const MazeModel& m) {
  std::string x =
      "<mujoco model=\"point_maze\">\n"
      "  <compiler inertiafromgeom=\"true\" angle=\"radian\"/>\n"
      "  <option timestep=\"0.01\" gravity=\"0 0 0\" iterations=\"20\" integrator=\"Euler\"/>\n"
      "  <default>\n"
      "    <joint damping=\"1\" limited=\"false\"/>\n"
      "    <geom friction=\".5 .1 .1\" density=\"1000\" margin=\"0.002\" condim=\"1\" contype=\"2\" conaffinity=\"1\"/>\n"
      "  </default>\n"
      "  <worldbody>\n"
      "    <geom name=\"ground\" size=\"40 40 0.25\" pos=\"0 0 -0.1\" type=\"plane\" contype=\"1\" conaffinity=\"0\"/>\n"
      "    <body name=\"particle\" pos=\"1.2 1.2 0\">\n"
      "      <geom name=\"particle_geom\" type=\"sphere\" size=\"0.1\" contype=\"1\"/>\n"
      "      <joint name=\"ball_x\" type=\"slide\" pos=\"0 0 0\" axis=\"1 0 0\"/>\n"
      "      <joint name=\"ball_y\" type=\"slide\" pos=\"0 0 0\" axis=\"0 1 0\"/>\n"
      "    </body>\n";
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      if (m.is_wall(r, c))
        x += "    <geom conaffinity=\"1\" type=\"box\" name=\"wall_" + std::to_string(r) + "_" + std::to_string(c) + "\" pos=\"" +
             std::to_string(r + 1) + " " + std::to_string(c + 1) + " 0\" size=\"0.5 0.5 0.2\"/>\n";
  x +=
      "  </worldbody>\n"
      "  <actuator>\n"
      "    <motor joint=\"ball_x\" ctrlrange=\"-1 1\" ctrllimited=\"true\" gear=\"100\"/>\n"
      "    <motor joint=\"ball_y\" ctrlrange=\"-1 1\" ctrllimited=\"true\" gear=\"100\"/>\n"
      "  </actuator>\n"
      "</mujoco>\n";
  return x;
}

}  // namespace qmp::sim::d4rl
