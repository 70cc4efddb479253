// `qmp model info FILE.xml`: the articulated model our MJCF loader (sim/mjcf) builds from a file:
// the link tree, joints, masses, sites, actuators.
// `qmp model check FILE.xml`: our dynamics against MuJoCo 2.2 on that file
// (sim/articulated/compare_mujoco.hpp): accelerations at random states, site positions and a
// 100-step trajectory, in double and in float. Prints each measure's largest error against its
// tolerance; exits 1 when any is above. Needs a build with MuJoCo (libmujoco-dev).
// Either way an element or attribute our loader does not support is an error naming its line.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/mjcf/mjcf.hpp"
#include "tools/qmp/commands.hpp"
#if defined(QMP_HAVE_MUJOCO)
#include <mujoco/mujoco.h>

#include "sim/articulated/compare_mujoco.hpp"
#endif

namespace qmp::cli {

namespace {

struct ModelOptions {
  std::string file;
  uint64_t seed = 11;
  double tol_double = 0;  // 0: the stated defaults
};

const char* joint_type_name(kernels::JointType t) { return t == kernels::JointType::kHinge ? "hinge" : "slide"; }

void print_info(const std::string& file) {
  const kernels::ArticulatedModel m = sim::mjcf::load_mjcf_file(file);
  std::vector<int> depth(m.nlink, 0);
  double total_mass = 0;
  for (int i = 0; i < m.nlink; ++i) {
    depth[i] = m.parent[i] < 0 ? 0 : depth[m.parent[i]] + 1;
    total_mass += m.inertia[i].m;
  }
  std::printf("model %s: %d links (one joint each; jointless bodies welded to their parent), %d site%s, %d actuator%s\n",
              file.c_str(), m.nlink, m.nsite, m.nsite == 1 ? "" : "s", m.nu, m.nu == 1 ? "" : "s");
  std::printf("timestep %g s, gravity (%g, %g, %g), total moving mass %.6g kg\n", m.timestep, m.gravity[0], m.gravity[1],
              m.gravity[2], total_mass);
  std::printf("tree (link: joint, type, mass, centre of mass in the link frame):\n");
  // Depth-first: children follow their parent (parent[i] < i), so print in that order by recursion.
  std::vector<std::vector<int>> children(m.nlink + 1);
  for (int i = 0; i < m.nlink; ++i) children[m.parent[i] < 0 ? m.nlink : m.parent[i]].push_back(i);
  std::printf("  world\n");
  auto print_link = [&](auto&& self, int i) -> void {
    const kernels::spatial::Vec3& c = m.inertia[i].c;
    std::printf("  %*s%s: joint %s, %s, mass %.6g kg, com (%.4g, %.4g, %.4g)\n", 2 * (depth[i] + 1), "",
                m.link_name[i].c_str(), m.joint_name[i].c_str(), joint_type_name(m.joint_type[i]), m.inertia[i].m, c[0], c[1],
                c[2]);
    for (int k : children[i]) self(self, k);
  };
  for (int r : children[m.nlink]) print_link(print_link, r);
  std::printf("joints:\n  %-4s %-16s %-6s %10s %10s %10s %s\n", "dof", "name", "type", "ref", "damping", "armature", "range");
  for (int i = 0; i < m.nlink; ++i) {
    char range[64] = "unlimited";
    if (m.limited[i]) std::snprintf(range, sizeof(range), "[%.4g, %.4g]", m.range_lo[i], m.range_hi[i]);
    std::printf("  %-4d %-16s %-6s %10.4g %10.4g %10.4g %s\n", i, m.joint_name[i].c_str(), joint_type_name(m.joint_type[i]),
                m.qpos0[i], m.damping[i], m.armature[i], range);
  }
  std::printf("sites:\n");
  if (m.nsite == 0) std::printf("  (none)\n");
  for (int s = 0; s < m.nsite; ++s)
    std::printf("  %-16s on %-16s at (%.4g, %.4g, %.4g)\n", m.site_name[s].c_str(),
                m.site_link[s] < 0 ? "world" : m.link_name[m.site_link[s]].c_str(), m.site_pos[s][0], m.site_pos[s][1],
                m.site_pos[s][2]);
  std::printf("actuators (motor: force = gear * ctrl; position: gear * kp * (ctrl - gear * q)):\n");
  if (m.nu == 0) std::printf("  (none)\n");
  for (int k = 0; k < m.nu; ++k) {
    char range[64] = "unlimited";
    if (m.ctrllimited[k]) std::snprintf(range, sizeof(range), "[%.4g, %.4g]", m.ctrl_lo[k], m.ctrl_hi[k]);
    const bool pos = m.actuator_type[k] == kernels::ActuatorType::kPosition;
    char kp[32] = "";
    if (pos) std::snprintf(kp, sizeof(kp), " kp %.4g", m.actuator_gain[k]);
    std::printf("  %-16s %-8s joint %-16s gear %-8.4g ctrlrange %s%s\n", m.actuator_name[k].c_str(), pos ? "position" : "motor",
                m.joint_name[m.actuator_link[k]].c_str(), m.gear[k], range, kp);
  }
  std::printf("top-level bodies (placements):\n");
  for (int t = 0; t < m.ntop; ++t) {
    int nl = 0, ng = 0;
    for (int i = 0; i < m.nlink; ++i) nl += m.link_top[i] == t;
    for (int g = 0; g < m.ngeom; ++g) ng += m.geom_top[g] == t;
    std::printf("  %-16s at (%.4g, %.4g, %.4g): %d link%s, %d geom%s\n", m.top_name[t].c_str(), m.top_pos[t][0], m.top_pos[t][1],
                m.top_pos[t][2], nl, nl == 1 ? "" : "s", ng, ng == 1 ? "" : "s");
  }
  static const char* kGeomType[] = {"plane", "sphere", "capsule", "box", "cylinder"};
  std::printf("geoms: %d\n", m.ngeom);
  for (int g = 0; g < m.ngeom; ++g)
    std::printf("  %-24s %-8s on %-16s size (%.4g, %.4g, %.4g) friction %.3g\n", m.geom_name[g].c_str(),
                kGeomType[int(m.geom_type[g])], m.geom_link[g] < 0 ? "world" : m.link_name[m.geom_link[g]].c_str(),
                m.geom_size[g][0], m.geom_size[g][1], m.geom_size[g][2], m.geom_friction[g]);
  std::printf("contact pairs: %d\n", m.npair);
  for (int p = 0; p < m.npair; ++p)
    std::printf("  %-24s %-24s friction %.3g margin %.3g\n", m.geom_name[m.pair_geom1[p]].c_str(),
                m.geom_name[m.pair_geom2[p]].c_str(), m.pair_friction[p], m.pair_margin[p]);
}

int run_check(const ModelOptions& o) {
#if defined(QMP_HAVE_MUJOCO)
  namespace art = sim::articulated;
  sim::mjcf::load_mjcf_file(o.file);  // our loader's errors (with the line) come first
  art::MujocoTolerances tol;
  std::string why;
  if (o.tol_double > 0) {
    tol = tol.scaled_double(o.tol_double);
    why = " (--tol-double)";
  } else if (art::mjcf_uses_fullinertia(o.file)) {
    tol = tol.with_fullinertia();
    why = " (relaxed: MuJoCo diagonalises a fullinertia to about 1e-8)";
  }
  const art::MujocoComparison c = art::compare_with_mujoco(o.file, tol, o.seed);
  const int v = mj_version();  // 222 for 2.2.2
  std::printf("qmp model check %s: ours against MuJoCo %d.%d.%d, contacts and limits off, seed %llu%s\n", o.file.c_str(),
              v / 100, v / 10 % 10, v % 10, static_cast<unsigned long long>(o.seed), why.c_str());
  std::printf("%-52s %11s %11s  %-4s %s\n", "measure", "max error", "tolerance", "", "worst at");
  int failed = 0;
  for (const art::MujocoMeasure& m : c.measures) {
    std::printf("%-52s %11.3g %11.3g  %-4s %s\n", m.what.c_str(), m.error, m.tolerance, m.ok() ? "ok" : "FAIL", m.where.c_str());
    failed += !m.ok();
  }
  if (failed) {
    std::fflush(stdout);  // the table first, then the verdict, also when both go to one file
    std::fprintf(stderr, "qmp model check: error: %s: %d of %zu measures above tolerance: ours and MuJoCo's dynamics differ\n",
                 o.file.c_str(), failed, c.measures.size());
    return 1;
  }
  std::printf("ok: every measure within its tolerance\n");
  return 0;
#else
  std::fprintf(stderr, "qmp model check: error: needs MuJoCo; this qmp was built without it (install libmujoco-dev, "
                       "tools/setup.sh, and rebuild). 'qmp model info' works without it.\n");
  return 1;
#endif
}

}  // namespace

void add_model_command(CLI::App& app) {
  auto o = std::make_shared<ModelOptions>();
  CLI::App* cmd = app.add_subcommand("model", "Inspect an MJCF model (info) or check our dynamics against MuJoCo on it (check)");
  cmd->require_subcommand(1);
  CLI::App* info = cmd->add_subcommand("info", "Print the model our loader builds: link tree, joints, masses, sites, actuators");
  info->add_option("file", o->file, "MJCF file")->required()->check(CLI::ExistingFile);
  info->callback([o] { print_info(o->file); });
  CLI::App* check = cmd->add_subcommand(
      "check", "Our dynamics against MuJoCo 2.2 on FILE: accelerations, sites, 100-step trajectory, double and float");
  check->add_option("file", o->file, "MJCF file")->required()->check(CLI::ExistingFile);
  check->add_option("--seed", o->seed, "Seed of the random states and controls")->check(seed_number());
  check->add_option("--tol-double", o->tol_double, "Tolerance for every double-precision measure (default: the stated ones)")
      ->check(finite_number())
      ->check(CLI::PositiveNumber);
  check->callback([o] {
    const int rc = run_check(*o);
    if (rc != 0) std::exit(rc);  // a failed check is not a usage error: no CLI11 help line
  });
}

}  // namespace qmp::cli
