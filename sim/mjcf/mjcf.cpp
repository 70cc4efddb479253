#include "sim/mjcf/mjcf.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <pugixml.hpp>

#include "sim/articulated/model_check.hpp"
#include "sim/io/text_file.hpp"

namespace qmp::sim::mjcf {

using kernels::ArticulatedModel;
using kernels::JointType;
using kernels::spatial::Mat3;
using kernels::spatial::Vec3;

namespace {

namespace lim = articulated;  // the limits (sim/articulated/model_check.hpp)

// Longest input value echoed in an error; longer ones are cut with "...".
constexpr size_t kMaxEchoChars = 60;
// Most numbers any attribute takes (fullinertia, fromto and gear take 6).
constexpr size_t kMaxListNumbers = 6;
// Norms below this are zero (MuJoCo's mjMINVAL).
constexpr double kMinNorm = 1e-12;

using io::one_line;

// An input value as echoed in an error: quoted, one line, bounded length.
std::string quoted(std::string_view v) {
  if (v.size() <= kMaxEchoChars) return "'" + one_line(v) + "'";
  return "'" + one_line(v.substr(0, kMaxEchoChars)) + "...'";
}

// A rigid pose: frame F given in frame G as (R_GF, p_GF).
struct Pose {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
  Pose operator*(const Pose& b) const { return {R * b.R, p + R * b.p}; }
  Pose inverse() const { return {R.transpose(), -(R.transpose() * p)}; }
};

using AttrMap = std::map<std::string, std::string>;

// The attributes each element may carry. Anything else is an error.
const std::map<std::string, std::set<std::string>>& allowed_attributes() {
  static const std::map<std::string, std::set<std::string>> a = {
      {"mujoco", {"model"}},
      {"compiler", {"angle", "eulerseq", "inertiafromgeom", "autolimits", "coordinate"}},
      {"option", {"timestep", "gravity", "integrator", "cone", "solver", "iterations", "tolerance", "noslip_iterations"}},
      {"default", {"class"}},
      {"worldbody", {}},
      {"body", {"name", "pos", "quat", "euler", "axisangle", "childclass"}},
      {"joint", {"name", "class", "type", "axis", "pos", "range", "limited", "damping", "armature", "ref"}},
      {"geom", {"name", "class", "type", "size", "fromto", "pos", "quat", "euler", "axisangle", "density", "mass", "rgba",
                "contype", "conaffinity", "condim", "friction", "margin", "group"}},
      {"inertial", {"pos", "quat", "euler", "axisangle", "mass", "diaginertia", "fullinertia"}},
      {"site", {"name", "class", "type", "size", "pos", "quat", "euler", "axisangle", "rgba", "group"}},
      {"actuator", {}},
      {"motor", {"name", "class", "joint", "gear", "ctrlrange", "ctrllimited", "forcerange", "forcelimited"}},
      {"position", {"name", "class", "joint", "kp", "gear", "ctrlrange", "ctrllimited", "forcerange", "forcelimited"}},
      {"contact", {}},
      {"pair", {"name", "geom1", "geom2", "friction", "margin", "condim"}},
      {"exclude", {"name", "body1", "body2"}},
  };
  return a;
}

class Loader {
 public:
  Loader(std::string xml, std::string source) : xml_(std::move(xml)), source_(std::move(source)) {}

  ArticulatedModel load() {
    const pugi::xml_parse_result res = doc_.load_buffer(xml_.data(), xml_.size());
    if (!res)
      throw MjcfError(one_line(source_) + ":" + std::to_string(line_of(res.offset)) + ": XML parse error: " + res.description());
    const pugi::xml_node root = doc_.document_element();
    if (std::string(root.name()) != "mujoco") fail(root, "the root element must be <mujoco>, found <" + one_line(root.name()) + ">");
    check_attributes(root);
    // Pass over the top level in a fixed order: compiler and defaults change how the rest reads.
    for (pugi::xml_node n : root.children()) {
      if (n.type() != pugi::node_element) continue;
      const std::string name = n.name();
      if (name != "compiler" && name != "option" && name != "default" && name != "worldbody" && name != "actuator" &&
          name != "contact")
        fail(n, "unsupported element <" + one_line(name) + ">");
    }
    for (pugi::xml_node n : root.children("compiler")) read_compiler(n);
    classes_["main"] = {};
    names_["body"].insert("world");  // MuJoCo's name of body 0 (an <exclude> may name it)
    for (pugi::xml_node n : root.children("default")) read_default(n, "main", true, 1);
    for (pugi::xml_node n : root.children("option")) read_option(n);
    for (pugi::xml_node wb : root.children("worldbody")) read_worldbody(wb);
    finalize_inertias();
    for (pugi::xml_node act : root.children("actuator")) read_actuator(act);
    for (pugi::xml_node c : root.children("contact")) read_contact(c);
    build_pairs(root);
    // The backstop: the model as the engine will see it (never fires for a model the checks
    // above let through; it names no line).
    try {
      articulated::check_model(m_);
    } catch (const articulated::ModelError& e) {
      throw MjcfError(one_line(source_) + ": " + e.what());
    }
    return std::move(m_);
  }

 private:
  // ---- errors and attribute access -------------------------------------------------------
  int line_of(ptrdiff_t offset) const {
    const ptrdiff_t end = std::min<ptrdiff_t>(offset, static_cast<ptrdiff_t>(xml_.size()));
    return 1 + static_cast<int>(std::count(xml_.begin(), xml_.begin() + std::max<ptrdiff_t>(end, 0), '\n'));
  }
  [[noreturn]] void fail(const pugi::xml_node& n, const std::string& msg) const {
    throw MjcfError(one_line(source_ + ":" + std::to_string(line_of(n.offset_debug())) + ": <" + n.name() + ">: " + msg));
  }

  void check_attributes(const pugi::xml_node& n, const std::string& as = "") const {
    const std::string kind = as.empty() ? std::string(n.name()) : as;
    const auto it = allowed_attributes().find(kind);
    if (it == allowed_attributes().end()) fail(n, "unsupported element <" + kind + ">");
    std::set<std::string> seen;
    for (pugi::xml_attribute a : n.attributes()) {
      if (!it->second.count(a.name())) fail(n, "unsupported attribute " + quoted(a.name()));
      if (!seen.insert(a.name()).second) fail(n, "attribute " + quoted(a.name()) + " is given twice");
    }
  }

  // Explicit attributes, over the element's class defaults, over "main".
  AttrMap resolve(const pugi::xml_node& n, const std::string& kind, const std::string& inherited_class) const {
    std::string cls = inherited_class;
    if (pugi::xml_attribute c = n.attribute("class")) cls = c.value();
    const auto cit = classes_.find(cls);
    if (cit == classes_.end()) fail(n, "unknown default class " + quoted(cls));
    AttrMap out;
    if (auto k = cit->second.find(kind); k != cit->second.end()) out = k->second;
    for (pugi::xml_attribute a : n.attributes()) out[a.name()] = a.value();
    return out;
  }

  // The numbers of a list attribute (none when it is absent), each finite in float: NaN, inf
  // and values past float's range (1e39) are errors here; each quantity's own range is
  // checked where it is read.
  std::vector<double> numbers(const pugi::xml_node& n, const AttrMap& a, const std::string& key,
                              size_t max_count = kMaxListNumbers) const {
    std::vector<double> v;
    auto it = a.find(key);
    if (it == a.end()) return v;
    std::istringstream in(it->second);
    std::string tok;
    while (in >> tok) {
      if (v.size() == max_count)
        fail(n, "attribute '" + key + "' takes at most " + std::to_string(max_count) + " numbers, got " + quoted(it->second));
      char* end = nullptr;
      const double x = std::strtod(tok.c_str(), &end);
      if (end != tok.c_str() + tok.size())
        fail(n, "attribute '" + key + "': " + quoted(it->second) + " is not a list of numbers");
      if (!std::isfinite(static_cast<float>(x)))
        fail(n, "attribute '" + key + "': " + quoted(tok) + " is not a finite number in float range");
      v.push_back(x);
    }
    return v;
  }
  // Exactly `count` numbers when the attribute is present (an empty value is an error too).
  std::vector<double> numbers_n(const pugi::xml_node& n, const AttrMap& a, const std::string& key, size_t count) const {
    if (!a.count(key)) return {};
    std::vector<double> v = numbers(n, a, key, count);
    if (v.size() != count)
      fail(n, "attribute '" + key + "' needs " + std::to_string(count) + " numbers, got " + std::to_string(v.size()));
    return v;
  }
  // A value in [lo, hi], compared in float (the type the engine uses): 1e-46 is 0 there.
  double in_range(const pugi::xml_node& n, const std::string& key, double v, double lo, double hi) const {
    const float f = static_cast<float>(v);
    if (!(f >= static_cast<float>(lo) && f <= static_cast<float>(hi)))
      fail(n, fmt::format("attribute '{}' = {} is out of range: expected {} to {} (in float)", key, v, lo, hi));
    return v;
  }
  // A value in (0, hi], compared in float.
  double positive(const pugi::xml_node& n, const std::string& key, double v, double hi) const {
    const float f = static_cast<float>(v);
    if (!(f > 0.0f && f <= static_cast<float>(hi)))
      fail(n, fmt::format("attribute '{}' = {} is out of range: expected > 0 and at most {} (in float)", key, v, hi));
    return v;
  }
  void all_in_range(const pugi::xml_node& n, const std::string& key, const std::vector<double>& v, double bound) const {
    for (double x : v) in_range(n, key, x, -bound, bound);
  }
  double number(const pugi::xml_node& n, const AttrMap& a, const std::string& key, double fallback) const {
    const std::vector<double> v = numbers_n(n, a, key, 1);
    return v.empty() ? fallback : v[0];
  }
  Vec3 vec3(const pugi::xml_node& n, const AttrMap& a, const std::string& key, const Vec3& fallback) const {
    const std::vector<double> v = numbers_n(n, a, key, 3);
    return v.empty() ? fallback : Vec3(v[0], v[1], v[2]);
  }
  std::string word(const pugi::xml_node& n, const AttrMap& a, const std::string& key, const std::string& fallback,
                   const std::set<std::string>& allowed) const {
    auto it = a.find(key);
    if (it == a.end()) return fallback;
    if (!allowed.count(it->second)) {
      std::string list;
      for (const std::string& s : allowed) list += (list.empty() ? "" : ", ") + s;
      fail(n, "attribute '" + key + "' = " + quoted(it->second) + " is not supported (expected one of: " + list + ")");
    }
    return it->second;
  }
  // "true" / "false" / "auto": auto is true when the range attribute is present.
  bool tristate(const pugi::xml_node& n, const AttrMap& a, const std::string& key, const std::string& range_key) const {
    const std::string v = word(n, a, key, "auto", {"true", "false", "auto"});
    if (v == "auto") return autolimits_ && a.count(range_key);
    return v == "true";
  }
  double angle_unit() const { return degrees_ ? std::numbers::pi / 180.0 : 1.0; }

  // Orientation from quat / euler / axisangle (at most one), relative to the parent frame.
  Mat3 orientation(const pugi::xml_node& n, const AttrMap& a) const {
    const int count = int(a.count("quat")) + int(a.count("euler")) + int(a.count("axisangle"));
    if (count > 1) fail(n, "give at most one of quat, euler, axisangle");
    if (a.count("quat")) {
      const std::vector<double> q = numbers_n(n, a, "quat", 4);
      Eigen::Quaterniond qq(q[0], q[1], q[2], q[3]);
      if (!(qq.norm() >= kMinNorm)) fail(n, "quat has zero norm");
      return qq.normalized().toRotationMatrix();
    }
    if (a.count("axisangle")) {
      const std::vector<double> v = numbers_n(n, a, "axisangle", 4);
      Vec3 axis(v[0], v[1], v[2]);
      if (!(axis.norm() >= kMinNorm)) fail(n, "axisangle has a zero axis");
      return Eigen::AngleAxisd(v[3] * angle_unit(), axis.normalized()).toRotationMatrix();
    }
    if (a.count("euler")) {
      const std::vector<double> e = numbers_n(n, a, "euler", 3);
      Mat3 R = Mat3::Identity();
      for (int k = 0; k < 3; ++k) {
        const char c = eulerseq_[k];
        const int axis = std::tolower(c) - 'x';
        const Mat3 Rk = Eigen::AngleAxisd(e[k] * angle_unit(), Vec3::Unit(axis)).toRotationMatrix();
        // Lower case: intrinsic (about the rotated axes, post-multiply); upper case: extrinsic.
        R = std::islower(c) ? Mat3(R * Rk) : Mat3(Rk * R);
      }
      return R;
    }
    return Mat3::Identity();
  }
  // A position within kMaxLength of its frame's origin.
  Vec3 position(const pugi::xml_node& n, const AttrMap& a, const std::string& key) const {
    const std::vector<double> v = numbers_n(n, a, key, 3);
    all_in_range(n, key, v, lim::kMaxLength);
    return v.empty() ? Vec3::Zero() : Vec3(v[0], v[1], v[2]);
  }
  Pose frame(const pugi::xml_node& n, const AttrMap& a) const { return {orientation(n, a), position(n, a, "pos")}; }

  // ---- top-level sections --------------------------------------------------------------
  void read_compiler(const pugi::xml_node& n) {
    check_attributes(n);
    AttrMap a;
    for (pugi::xml_attribute at : n.attributes()) a[at.name()] = at.value();
    degrees_ = word(n, a, "angle", "degree", {"degree", "radian"}) == "degree";
    eulerseq_ = a.count("eulerseq") ? a["eulerseq"] : "xyz";
    if (eulerseq_.size() != 3 || !std::all_of(eulerseq_.begin(), eulerseq_.end(), [](char c) {
          return std::string("xyzXYZ").find(c) != std::string::npos;
        }))
      fail(n, "attribute 'eulerseq' = " + quoted(eulerseq_) + " must be three of x, y, z, X, Y, Z");
    word(n, a, "inertiafromgeom", "auto", {"true", "auto"});
    word(n, a, "coordinate", "local", {"local"});
    autolimits_ = word(n, a, "autolimits", "true", {"true", "false"}) == "true";
  }

  void read_option(const pugi::xml_node& n) {
    check_attributes(n);
    for (pugi::xml_node c : n.children())
      if (c.type() == pugi::node_element) fail(c, "unsupported element <" + one_line(c.name()) + "> in <option>");
    AttrMap a;
    for (pugi::xml_attribute at : n.attributes()) a[at.name()] = at.value();
    m_.timestep = in_range(n, "timestep", number(n, a, "timestep", m_.timestep), lim::kMinTimestep, lim::kMaxTimestep);
    m_.gravity = vec3(n, a, "gravity", m_.gravity);  // finite in float; no other bound
    word(n, a, "integrator", "Euler", {"Euler"});
    // The contact solver's settings: read so a file MuJoCo runs loads, checked, and otherwise
    // without effect (our contact solver is not MuJoCo's).
    word(n, a, "cone", "pyramidal", {"pyramidal", "elliptic"});
    word(n, a, "solver", "Newton", {"PGS", "CG", "Newton"});
    in_range(n, "iterations", number(n, a, "iterations", 100), 0, 1e6);
    in_range(n, "tolerance", number(n, a, "tolerance", 1e-8), 0, 1);
    in_range(n, "noslip_iterations", number(n, a, "noslip_iterations", 0), 0, 1e6);
  }

  void read_default(const pugi::xml_node& n, const std::string& parent_class, bool top, int depth) {
    check_attributes(n);
    if (depth > lim::kMaxDefaultDepth) fail(n, "<default> nested deeper than " + std::to_string(lim::kMaxDefaultDepth));
    std::string cls = n.attribute("class") ? n.attribute("class").value() : (top ? "main" : "");
    if (cls.empty()) fail(n, "a nested <default> needs a class");
    if (!top || cls != "main") {
      if (classes_.count(cls) && cls != "main") fail(n, "default class " + quoted(cls) + " is defined twice");
      if (classes_.size() >= size_t(lim::kMaxDefaultClasses))
        fail(n, "more than " + std::to_string(lim::kMaxDefaultClasses) + " default classes");
      classes_[cls] = classes_[parent_class];
    }
    for (pugi::xml_node c : n.children()) {
      if (c.type() != pugi::node_element) continue;
      const std::string kind = c.name();
      if (kind == "default") {
        read_default(c, cls, false, depth + 1);
        continue;
      }
      if (kind != "joint" && kind != "geom" && kind != "site" && kind != "motor" && kind != "position")
        fail(c, "unsupported element <" + one_line(kind) + "> in <default>");
      check_attributes(c);
      if (c.attribute("class")) fail(c, "attribute 'class' is not allowed inside <default>");
      // <motor> and <position> share one actuator default, as in MuJoCo (a motor ignores kp).
      const std::string stored = kind == "motor" || kind == "position" ? "actuator" : kind;
      for (pugi::xml_attribute at : c.attributes()) classes_[cls][stored][at.name()] = at.value();
      for (pugi::xml_node cc : c.children())
        if (cc.type() == pugi::node_element) fail(cc, "unexpected child element <" + one_line(cc.name()) + ">");
    }
  }

  void read_worldbody(const pugi::xml_node& wb) {
    check_attributes(wb);
    // The world: link -1, body frame = world frame.
    BodyCtx world{-1, Pose{}, "main", /*body=*/0, /*top=*/-1};
    read_body_contents(wb, world, /*is_world=*/true, 0);
  }

  struct GeomMass {
    double m;
    Vec3 c;   // centre in the link frame
    Mat3 Ic;  // about the centre, link axes
  };

  struct BodyCtx {
    int link;        // the link this body's contents belong to (-1 = world)
    Pose X_LB;       // this body's frame in that link's frame
    std::string childclass;
    int body = 0;    // the MJCF body (0 = world), for <exclude>
    int top = -1;    // the top-level body it is under (-1 = the world body itself)
  };

  // A link's mass properties accumulated from its (welded) bodies' geoms or inertials.
  struct MassAccum {
    double m = 0.0;
    Vec3 mc = Vec3::Zero();   // sum m * c
    Mat3 I_o = Mat3::Zero();  // inertia about the link origin
    void add(double mass, const Vec3& c, const Mat3& Ic) {
      m += mass;
      mc += mass * c;
      I_o += Ic + mass * (c.squaredNorm() * Mat3::Identity() - c * c.transpose());
    }
  };

  void read_body_contents(const pugi::xml_node& body, const BodyCtx& ctx, bool is_world, int depth) {
    bool has_inertial = false;
    std::vector<GeomMass> geom_mass;  // this body's geoms; used unless it has an <inertial>
    for (pugi::xml_node c : body.children()) {
      if (c.type() != pugi::node_element) continue;
      const std::string kind = c.name();
      if (kind == "body") {
        read_body(c, ctx, depth + 1);
      } else if (kind == "geom") {
        read_geom(c, ctx, is_world, geom_mass);
      } else if (kind == "site") {
        read_site(c, ctx);
      } else if (kind == "inertial") {
        if (is_world) fail(c, "<inertial> is not allowed in <worldbody>");
        if (has_inertial) fail(c, "a body has at most one <inertial>");
        has_inertial = true;
        read_inertial(c, ctx);
      } else if (kind == "joint") {
        if (is_world) fail(c, "<joint> is not allowed in <worldbody>");
        // Handled by read_body before the contents.
      } else {
        fail(c, "unsupported element <" + one_line(kind) + ">");
      }
    }
    // With an <inertial>, the body's geoms carry no mass (MuJoCo's inertiafromgeom="auto").
    if (!is_world && !has_inertial && ctx.link >= 0)  // bodies welded to the world carry no dynamics
      for (const GeomMass& g : geom_mass) accum_[ctx.link].add(g.m, g.c, g.Ic);
  }

  void read_body(const pugi::xml_node& n, const BodyCtx& parent, int depth) {
    check_attributes(n);
    // The loader recurses once per level: bounding the depth bounds its stack.
    if (depth > lim::kMaxBodyDepth) fail(n, "<body> nested deeper than " + std::to_string(lim::kMaxBodyDepth));
    if (body_count_ >= lim::kMaxBodies) fail(n, "more than " + std::to_string(lim::kMaxBodies) + " bodies");
    AttrMap a;
    for (pugi::xml_attribute at : n.attributes()) a[at.name()] = at.value();
    const Pose X_PB = frame(n, a);  // body in parent body
    BodyCtx ctx{parent.link, parent.X_LB * X_PB, a.count("childclass") ? a["childclass"] : parent.childclass};
    if (!classes_.count(ctx.childclass)) fail(n, "unknown childclass " + quoted(ctx.childclass));
    if (a.count("name")) unique_name(n, "body", a["name"]);
    const std::string body_name = a.count("name") ? a["name"] : "body" + std::to_string(body_count_);
    ++body_count_;
    ctx.body = static_cast<int>(body_names_.size());
    body_names_.push_back(body_name);
    if (parent.top < 0) {  // a direct child of <worldbody>: a placement of its own
      ctx.top = m_.ntop++;
      m_.top_name.push_back(body_name);
      m_.top_pos.push_back(X_PB.p);
    } else {
      ctx.top = parent.top;
    }

    std::vector<pugi::xml_node> joints;
    for (pugi::xml_node j : n.children("joint")) joints.push_back(j);
    if (joints.size() > 1) fail(joints[1], "more than one joint in a body is not supported (body " + quoted(body_name) + ")");
    if (joints.size() == 1) {
      const pugi::xml_node jn = joints[0];
      check_attributes(jn);
      for (pugi::xml_node cc : jn.children())
        if (cc.type() == pugi::node_element) fail(cc, "unexpected child element <" + one_line(cc.name()) + ">");
      if (m_.nlink >= lim::kMaxLinks) fail(jn, "more than " + std::to_string(lim::kMaxLinks) + " joints (the engine's limit)");
      const AttrMap ja = resolve(jn, "joint", ctx.childclass);
      if (ja.count("name")) unique_name(jn, "joint", ja.at("name"));
      const std::string type = word(jn, ja, "type", "hinge", {"hinge", "slide"});
      Vec3 axis = vec3(jn, ja, "axis", Vec3::UnitZ());
      if (!(axis.norm() >= kMinNorm)) fail(jn, "joint axis has zero length");
      axis.normalize();
      const Vec3 anchor = position(jn, ja, "pos");
      // Link frame: origin at the anchor, z along the axis, chosen as a signed permutation of
      // the body axes when the axis is a coordinate axis (keeps the transforms sparse).
      const Pose X_BL{frame_with_z(axis), anchor};
      const Pose X_PL = ctx.X_LB * X_BL;  // new link in the parent link
      const int link = m_.nlink++;
      m_.parent.push_back(parent.link);
      kernels::spatial::Transform X;
      X.E = X_PL.R.transpose();
      X.r = X_PL.p;
      m_.X_tree.push_back(X);
      const bool hinge = type == "hinge";
      const double unit = hinge ? angle_unit() : 1.0;
      m_.joint_type.push_back(hinge ? JointType::kHinge : JointType::kSlide);
      // Joint values are bounded in radians or metres, whatever unit the file uses.
      const double joint_bound = lim::kMaxJointValue / unit;
      m_.qpos0.push_back(in_range(jn, "ref", number(jn, ja, "ref", 0.0), -joint_bound, joint_bound) * unit);
      m_.armature.push_back(in_range(jn, "armature", number(jn, ja, "armature", 0.0), 0.0, lim::kMaxArmature));
      m_.damping.push_back(in_range(jn, "damping", number(jn, ja, "damping", 0.0), 0.0, lim::kMaxDamping));
      const std::vector<double> range = numbers_n(jn, ja, "range", 2);
      all_in_range(jn, "range", range, joint_bound);
      const bool limited = tristate(jn, ja, "limited", "range");
      if (limited && range.empty()) fail(jn, "limited joint without a range");
      if (limited && !(range[0] < range[1])) fail(jn, "joint range must have lower < upper");
      m_.limited.push_back(limited);
      m_.range_lo.push_back(range.empty() ? 0.0 : range[0] * unit);
      m_.range_hi.push_back(range.empty() ? 0.0 : range[1] * unit);
      m_.link_name.push_back(body_name);
      m_.joint_name.push_back(ja.count("name") ? ja.at("name") : "joint" + std::to_string(link));
      m_.link_top.push_back(ctx.top);
      m_.inertia.emplace_back();
      accum_.emplace_back();
      link_node_.push_back(n);
      ctx.link = link;
      ctx.X_LB = X_BL.inverse();
    }
    read_body_contents(n, ctx, false, depth);
  }

  // Names of one kind are unique (MuJoCo's rule): a motor or a task names exactly one.
  void unique_name(const pugi::xml_node& n, const std::string& kind, const std::string& name) {
    if (!names_[kind].insert(name).second) fail(n, "repeated " + kind + " name " + quoted(name));
  }

  static Mat3 frame_with_z(const Vec3& z) {
    int k = 0;  // the body axis least aligned with z
    for (int i = 1; i < 3; ++i)
      if (std::abs(z[i]) < std::abs(z[k])) k = i;
    Vec3 x = Vec3::Unit(k) - z[k] * z;
    x.normalize();
    Mat3 R;
    R.col(0) = x;
    R.col(1) = z.cross(x);
    R.col(2) = z;
    return R;
  }

  void read_geom(const pugi::xml_node& n, const BodyCtx& ctx, bool is_world, std::vector<GeomMass>& out) {
    check_attributes(n);
    if (++geom_count_ > lim::kMaxGeoms) fail(n, "more than " + std::to_string(lim::kMaxGeoms) + " geoms");
    for (pugi::xml_node cc : n.children())
      if (cc.type() == pugi::node_element) fail(cc, "unexpected child element <" + one_line(cc.name()) + ">");
    const AttrMap a = resolve(n, "geom", ctx.childclass);
    if (a.count("name")) unique_name(n, "geom", a.at("name"));
    const std::string type = word(n, a, "type", "sphere", {"plane", "sphere", "capsule", "cylinder", "box"});
    std::vector<double> size = numbers(n, a, "size", 3);
    Pose X_BG = frame(n, a);
    if (a.count("fromto")) {
      if (type != "capsule" && type != "cylinder") fail(n, "fromto is supported for capsule and cylinder geoms only");
      if (a.count("pos") || a.count("quat") || a.count("euler") || a.count("axisangle"))
        fail(n, "fromto cannot be combined with pos or an orientation");
      const std::vector<double> ft = numbers_n(n, a, "fromto", 6);
      all_in_range(n, "fromto", ft, lim::kMaxLength);
      const Vec3 from(ft[0], ft[1], ft[2]), to(ft[3], ft[4], ft[5]);
      const Vec3 d = to - from;
      if (!(d.norm() >= kMinNorm)) fail(n, "fromto has zero length");
      X_BG.p = 0.5 * (from + to);
      X_BG.R = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), d.normalized()).toRotationMatrix();
      if (size.empty()) fail(n, "geom needs a size (radius)");
      size.resize(2);
      size[1] = 0.5 * d.norm();
    }
    if (type == "plane") {
      // MuJoCo's rule: a plane is static. Its size is (half-x, half-y, grid spacing), 0 = infinite.
      if (ctx.link >= 0) fail(n, "a plane geom must be in <worldbody> or a body welded to it (no joint above it)");
      for (double x : size) in_range(n, "size", x, 0.0, lim::kMaxLength);
    } else {
      const size_t need = type == "sphere" ? 1 : type == "box" ? 3 : 2;
      if (size.size() < need) fail(n, "geom type '" + type + "' needs " + std::to_string(need) + " size values");
      for (size_t k = 0; k < need; ++k) positive(n, "size", size[k], lim::kMaxLength);
    }
    record_geom(n, a, type, size, ctx, ctx.X_LB * X_BG);
    if (is_world || type == "plane") return;  // world geoms are fixed: no dynamic effect

    // Volume and unit-density inertia about the geom centre, in the geom frame.
    double vol = 0.0;
    Vec3 I1 = Vec3::Zero();  // per unit mass
    const double r = size[0];
    if (type == "sphere") {
      vol = 4.0 / 3.0 * std::numbers::pi * r * r * r;
      I1.setConstant(0.4 * r * r);
    } else if (type == "box") {
      const double x = size[0], y = size[1], z = size[2];
      vol = 8.0 * x * y * z;
      I1 << (y * y + z * z) / 3.0, (x * x + z * z) / 3.0, (x * x + y * y) / 3.0;
    } else if (type == "cylinder") {
      const double h = 2.0 * size[1];
      vol = std::numbers::pi * r * r * h;
      I1 << (3 * r * r + h * h) / 12.0, (3 * r * r + h * h) / 12.0, r * r / 2.0;
    } else {  // capsule: a cylinder and two hemispheres
      const double h = 2.0 * size[1];
      const double v_cyl = std::numbers::pi * r * r * h, v_sph = 4.0 / 3.0 * std::numbers::pi * r * r * r;
      vol = v_cyl + v_sph;
      const double t = (v_cyl * (3 * r * r + h * h) / 12.0 + v_sph * (0.4 * r * r + h * h / 4.0 + 3.0 * h * r / 8.0)) / vol;
      I1 << t, t, (v_cyl * r * r / 2.0 + v_sph * 0.4 * r * r) / vol;
    }
    double mass = in_range(n, "density", number(n, a, "density", 1000.0), 0.0, lim::kMaxDensity) * vol;
    if (a.count("mass")) mass = number(n, a, "mass", 0.0);
    if (!(mass >= 0.0 && mass <= lim::kMaxMass))
      fail(n, fmt::format("geom mass {} (from {}) is out of range: expected 0 to {}", mass,
                          a.count("mass") ? "mass" : "density x volume", lim::kMaxMass));
    const Pose X_LG = ctx.X_LB * X_BG;
    const Mat3 Ic = X_LG.R * (mass * I1).asDiagonal() * X_LG.R.transpose();
    out.push_back({mass, X_LG.p, Ic});
  }

  // The geom as contacts see it (model.hpp's geom_* fields).
  void record_geom(const pugi::xml_node& n, const AttrMap& a, const std::string& type, const std::vector<double>& size,
                   const BodyCtx& ctx, const Pose& X_LG) {
    using kernels::GeomType;
    m_.geom_type.push_back(type == "plane"    ? GeomType::kPlane
                           : type == "sphere" ? GeomType::kSphere
                           : type == "capsule" ? GeomType::kCapsule
                           : type == "box"    ? GeomType::kBox
                                              : GeomType::kCylinder);
    m_.geom_link.push_back(ctx.link);
    m_.geom_top.push_back(ctx.top);
    m_.geom_pos.push_back(X_LG.p);
    m_.geom_R.push_back(X_LG.R);
    Vec3 sz = Vec3::Zero();
    for (size_t k = 0; k < std::min<size_t>(size.size(), 3); ++k) sz[k] = size[k];
    if (type == "sphere") sz[1] = sz[2] = 0.0;
    if (type == "capsule" || type == "cylinder") sz[2] = 0.0;
    m_.geom_size.push_back(sz);
    const std::vector<double> friction = numbers(n, a, "friction", 3);
    if (a.count("friction") && friction.empty()) fail(n, "attribute 'friction' needs 1 to 3 numbers");
    m_.geom_friction.push_back(friction.empty() ? 1.0 : in_range(n, "friction", friction[0], 0.0, lim::kMaxFriction));
    m_.geom_margin.push_back(in_range(n, "margin", number(n, a, "margin", 0.0), 0.0, lim::kMaxLength));
    m_.geom_contype.push_back(bitmask(n, a, "contype"));
    m_.geom_conaffinity.push_back(bitmask(n, a, "conaffinity"));
    geom_condim_.push_back(condim(n, a));
    geom_body_.push_back(ctx.body);
    geom_node_.push_back(n);
    m_.geom_name.push_back(a.count("name") ? a.at("name") : "geom" + std::to_string(m_.ngeom));
    ++m_.ngeom;
  }
  // contype / conaffinity: a non-negative int (MuJoCo's type), default 1.
  unsigned bitmask(const pugi::xml_node& n, const AttrMap& a, const std::string& key) const {
    const double v = in_range(n, key, number(n, a, key, 1.0), 0.0, 2147483647.0);
    if (v != std::floor(v)) fail(n, fmt::format("attribute '{}' = {} must be an integer", key, v));
    return static_cast<unsigned>(v);
  }
  int condim(const pugi::xml_node& n, const AttrMap& a) const {
    const double v = number(n, a, "condim", 3.0);
    if (v != 1.0 && v != 3.0 && v != 4.0 && v != 6.0) fail(n, fmt::format("attribute 'condim' = {} must be 1, 3, 4 or 6", v));
    return static_cast<int>(v);
  }

  // ---- <contact>: explicit pairs and body-pair excludes -----------------------------------
  int geom_by_name(const pugi::xml_node& n, const AttrMap& a, const std::string& key) const {
    if (!a.count(key)) fail(n, "needs attribute '" + key + "'");
    for (int g = 0; g < m_.ngeom; ++g)
      if (m_.geom_name[g] == a.at(key)) return g;
    fail(n, "attribute '" + key + "' names unknown geom " + quoted(a.at(key)));
  }
  int body_by_name(const pugi::xml_node& n, const AttrMap& a, const std::string& key) const {
    if (!a.count(key)) fail(n, "needs attribute '" + key + "'");
    for (size_t b = 0; b < body_names_.size(); ++b)
      if (body_names_[b] == a.at(key)) return static_cast<int>(b);
    fail(n, "attribute '" + key + "' names unknown body " + quoted(a.at(key)));
  }

  void read_contact(const pugi::xml_node& c) {
    check_attributes(c);
    for (pugi::xml_node n : c.children()) {
      if (n.type() != pugi::node_element) continue;
      const std::string kind = n.name();
      if (kind != "pair" && kind != "exclude") fail(n, "unsupported element <" + one_line(kind) + "> in <contact> (only <pair>, <exclude>)");
      check_attributes(n);
      for (pugi::xml_node cc : n.children())
        if (cc.type() == pugi::node_element) fail(cc, "unexpected child element <" + one_line(cc.name()) + ">");
      AttrMap a;
      for (pugi::xml_attribute at : n.attributes()) a[at.name()] = at.value();
      if (kind == "exclude") {
        const int b1 = body_by_name(n, a, "body1"), b2 = body_by_name(n, a, "body2");
        excludes_.insert({std::min(b1, b2), std::max(b1, b2)});
        continue;
      }
      if (m_.npair >= lim::kMaxPairs) fail(n, "more than " + std::to_string(lim::kMaxPairs) + " contact pairs");
      const int g1 = geom_by_name(n, a, "geom1"), g2 = geom_by_name(n, a, "geom2");
      if (g1 == g2) fail(n, "geom1 and geom2 name the same geom " + quoted(a.at("geom1")));
      for (int g : {g1, g2})
        if (m_.geom_type[g] == kernels::GeomType::kCylinder)
          fail(n, "geom " + quoted(m_.geom_name[g]) + " is a cylinder: our contact engine collides planes, spheres, "
                  "capsules and boxes (make it a capsule)");
      if (m_.geom_type[g1] == kernels::GeomType::kPlane && m_.geom_type[g2] == kernels::GeomType::kPlane)
        fail(n, "two planes cannot collide");
      // MuJoCo's pair friction has 5 values (2 sliding, torsional, 2 rolling); we use the first.
      const std::vector<double> friction = numbers(n, a, "friction", 5);
      if (a.count("friction") && friction.empty()) fail(n, "attribute 'friction' needs 1 to 5 numbers");
      // MuJoCo 2.2 gives a <pair> its own defaults (friction 1, margin 0, condim 3), not the
      // geoms' values: checked against mj_loadXML (tests/sim/articulated/articulated_mujoco_test.cpp).
      add_pair(g1, g2, friction.empty() ? 1.0 : in_range(n, "friction", friction[0], 0.0, lim::kMaxFriction),
               in_range(n, "margin", number(n, a, "margin", 0.0), 0.0, lim::kMaxLength), condim(n, a));
    }
  }

  void add_pair(int g1, int g2, double friction, double margin, int condim) {
    m_.pair_geom1.push_back(g1);
    m_.pair_geom2.push_back(g2);
    m_.pair_friction.push_back(friction);
    m_.pair_margin.push_back(margin);
    m_.pair_condim.push_back(condim);
    ++m_.npair;
  }

  // The filtered pairs after the explicit ones (model.hpp states the rule; MuJoCo 2.2's
  // filterBodyPair and filterBitmask in engine_collision_driver.c).
  void build_pairs(const pugi::xml_node& root) {
    std::set<std::pair<int, int>> explicit_pairs;
    for (int p = 0; p < m_.npair; ++p)
      explicit_pairs.insert({std::min(m_.pair_geom1[p], m_.pair_geom2[p]), std::max(m_.pair_geom1[p], m_.pair_geom2[p])});
    for (int g1 = 0; g1 < m_.ngeom; ++g1) {
      for (int g2 = g1 + 1; g2 < m_.ngeom; ++g2) {
        if (!((m_.geom_contype[g1] & m_.geom_conaffinity[g2]) || (m_.geom_contype[g2] & m_.geom_conaffinity[g1]))) continue;
        const int l1 = m_.geom_link[g1], l2 = m_.geom_link[g2];
        if (l1 == l2) continue;  // welded together (the world's geoms among themselves too)
        if (l1 >= 0 && l2 >= 0 && (m_.parent[l1] == l2 || m_.parent[l2] == l1)) continue;
        const int b1 = geom_body_[g1], b2 = geom_body_[g2];
        if (excludes_.count({std::min(b1, b2), std::max(b1, b2)})) continue;
        if (explicit_pairs.count({g1, g2})) continue;
        for (int g : {g1, g2})
          if (m_.geom_type[g] == kernels::GeomType::kCylinder)
            fail(geom_node_[g], "cylinder geom " + quoted(m_.geom_name[g]) +
                                    " would collide (contype/conaffinity): our contact engine collides planes, spheres, "
                                    "capsules and boxes (make it a capsule, or set contype=\"0\" conaffinity=\"0\")");
        if (m_.npair >= lim::kMaxPairs)
          fail(root, "more than " + std::to_string(lim::kMaxPairs) +
                         " contact pairs: set contype/conaffinity so fewer geoms collide, or use an explicit <pair> list");
        add_pair(g1, g2, std::max(m_.geom_friction[g1], m_.geom_friction[g2]), std::max(m_.geom_margin[g1], m_.geom_margin[g2]),
                 std::max(geom_condim_[g1], geom_condim_[g2]));
      }
    }
  }

  void read_inertial(const pugi::xml_node& n, const BodyCtx& ctx) {
    check_attributes(n);
    AttrMap a;
    for (pugi::xml_attribute at : n.attributes()) a[at.name()] = at.value();
    if (!a.count("mass")) fail(n, "<inertial> needs a mass");
    const double mass = in_range(n, "mass", number(n, a, "mass", 0.0), 0.0, lim::kMaxMass);
    Mat3 I = Mat3::Zero();
    if (a.count("diaginertia") && a.count("fullinertia")) fail(n, "give diaginertia or fullinertia, not both");
    std::string key;
    if (a.count("diaginertia")) {
      key = "diaginertia";
      const Vec3 d = vec3(n, a, "diaginertia", Vec3::Zero());
      I = d.asDiagonal();
    } else if (a.count("fullinertia")) {
      key = "fullinertia";
      const std::vector<double> f = numbers_n(n, a, "fullinertia", 6);  // xx yy zz xy xz yz
      I << f[0], f[3], f[4], f[3], f[1], f[5], f[4], f[5], f[2];
    } else {
      fail(n, "<inertial> needs diaginertia or fullinertia");
    }
    check_principal_moments(n, key, I);
    const Pose X_LI = ctx.X_LB * frame(n, a);
    if (ctx.link < 0) return;  // welded to the world
    accum_[ctx.link].add(mass, X_LI.p, X_LI.R * I * X_LI.R.transpose());
  }

  // MuJoCo's compiler rule: principal moments non-negative and each at most the sum of the
  // other two (the triangle inequality every rigid body satisfies).
  void check_principal_moments(const pugi::xml_node& n, const std::string& key, const Mat3& I) const {
    const Eigen::SelfAdjointEigenSolver<Mat3> eig(I, Eigen::EigenvaluesOnly);
    const Vec3 p = eig.eigenvalues();
    const double tol = 1e-9 * p.cwiseAbs().maxCoeff();
    if (!(p.minCoeff() >= -tol)) fail(n, "attribute '" + key + "': the principal moments must be non-negative");
    if (!(p[0] + p[1] >= p[2] - tol)) fail(n, "attribute '" + key + "': the principal moments must satisfy A + B >= C");
  }

  void read_site(const pugi::xml_node& n, const BodyCtx& ctx) {
    check_attributes(n);
    if (m_.nsite >= lim::kMaxSites) fail(n, "more than " + std::to_string(lim::kMaxSites) + " sites");
    const AttrMap a = resolve(n, "site", ctx.childclass);
    if (a.count("name")) unique_name(n, "site", a.at("name"));
    word(n, a, "type", "sphere", {"sphere", "capsule", "cylinder", "box", "ellipsoid"});
    all_in_range(n, "size", numbers(n, a, "size", 3), lim::kMaxLength);
    const Pose X_LS = ctx.X_LB * frame(n, a);
    m_.site_link.push_back(ctx.link);
    m_.site_top.push_back(ctx.top);
    m_.site_pos.push_back(X_LS.p);
    m_.site_R.push_back(X_LS.R);
    m_.site_name.push_back(a.count("name") ? a.at("name") : "site" + std::to_string(m_.nsite));
    ++m_.nsite;
  }

  void read_actuator(const pugi::xml_node& act) {
    check_attributes(act);
    for (pugi::xml_node n : act.children()) {
      if (n.type() != pugi::node_element) continue;
      const std::string kind = n.name();
      if (kind != "motor" && kind != "position")
        fail(n, "unsupported actuator <" + one_line(kind) + "> (only <motor>, <position>)");
      check_attributes(n);
      for (pugi::xml_node cc : n.children())
        if (cc.type() == pugi::node_element) fail(cc, "unexpected child element <" + one_line(cc.name()) + ">");
      if (m_.nu >= lim::kMaxActuators) fail(n, "more than " + std::to_string(lim::kMaxActuators) + " actuators");
      const AttrMap a = resolve(n, "actuator", "main");
      if (n.attribute("name")) unique_name(n, "actuator", n.attribute("name").value());
      if (!a.count("joint")) fail(n, kind + " needs a joint");
      const std::string jname = a.at("joint");
      int link = -1;
      for (int i = 0; i < m_.nlink; ++i)
        if (m_.joint_name[i] == jname) link = i;
      if (link < 0) fail(n, kind + " names unknown joint " + quoted(jname));
      const std::vector<double> gear = numbers(n, a, "gear", 6);
      if (!gear.empty()) in_range(n, "gear", gear[0], -lim::kMaxGear, lim::kMaxGear);
      if (gear.size() > 1)
        for (size_t k = 1; k < gear.size(); ++k)
          if (gear[k] != 0.0) fail(n, "only the first gear component is supported for a joint " + kind);
      const std::vector<double> range = numbers_n(n, a, "ctrlrange", 2);
      all_in_range(n, "ctrlrange", range, lim::kMaxCtrl);
      const bool limited = tristate(n, a, "ctrllimited", "ctrlrange");
      if (limited && range.empty()) fail(n, "ctrllimited " + kind + " without a ctrlrange");
      if (limited && !(range[0] < range[1])) fail(n, "ctrlrange must have lower < upper");
      const std::vector<double> frange = numbers_n(n, a, "forcerange", 2);
      all_in_range(n, "forcerange", frange, lim::kMaxForce);
      const bool flimited = tristate(n, a, "forcelimited", "forcerange");
      if (flimited && frange.empty()) fail(n, "forcelimited " + kind + " without a forcerange");
      if (flimited && !(frange[0] < frange[1])) fail(n, "forcerange must have lower < upper");
      // MuJoCo's <position>: gainprm = [kp], biasprm = [0, -kp, 0]; kp defaults to 1.
      const bool position = kind == "position";
      const double kp = position ? in_range(n, "kp", number(n, a, "kp", 1.0), 0.0, lim::kMaxGain) : 0.0;
      m_.actuator_link.push_back(link);
      m_.actuator_type.push_back(position ? kernels::ActuatorType::kPosition : kernels::ActuatorType::kMotor);
      m_.gear.push_back(gear.empty() ? 1.0 : gear[0]);
      m_.actuator_gain.push_back(position ? kp : 1.0);
      m_.actuator_bias_q.push_back(position ? -kp : 0.0);
      m_.ctrllimited.push_back(limited);
      m_.ctrl_lo.push_back(range.empty() ? 0.0 : range[0]);
      m_.ctrl_hi.push_back(range.empty() ? 0.0 : range[1]);
      m_.forcelimited.push_back(flimited);
      m_.force_lo.push_back(frange.empty() ? 0.0 : frange[0]);
      m_.force_hi.push_back(frange.empty() ? 0.0 : frange[1]);
      m_.actuator_name.push_back(n.attribute("name") ? n.attribute("name").value() : kind + std::to_string(m_.nu));
      ++m_.nu;
    }
  }

  // Convert the accumulated mass of every link to (m, c, Ic).
  void finalize_inertias() {
    for (int i = 0; i < m_.nlink; ++i) {
      const MassAccum& acc = accum_[i];
      kernels::spatial::RigidInertia& I = m_.inertia[i];
      I.m = acc.m;
      I.c = acc.m > 0 ? Vec3(acc.mc / acc.m) : Vec3::Zero();
      I.Ic = acc.I_o - acc.m * (I.c.squaredNorm() * Mat3::Identity() - I.c * I.c.transpose());
      // MuJoCo's rule: a body that moves has mass (else its joint's acceleration is undefined).
      if (!(static_cast<float>(I.m) >= static_cast<float>(lim::kMinMovingMass)))
        fail(link_node_[i], "body " + quoted(m_.link_name[i]) +
                                " has a joint but no mass: give it a geom with a size and a mass or density, or an <inertial>");
    }
  }

  std::string xml_, source_;
  pugi::xml_document doc_;
  ArticulatedModel m_;
  std::map<std::string, std::map<std::string, AttrMap>> classes_;  // class -> element kind -> attributes
  std::vector<MassAccum> accum_;                                   // (nlink)
  std::vector<pugi::xml_node> link_node_;                          // (nlink) the <body> of each link
  std::map<std::string, std::set<std::string>> names_;             // kind -> names given so far
  std::vector<std::string> body_names_{"world"};                   // (nbody) MJCF bodies, 0 = the world
  std::vector<int> geom_body_;                                     // (ngeom) the MJCF body of each geom
  std::vector<pugi::xml_node> geom_node_;                          // (ngeom) its element, for errors
  std::vector<int> geom_condim_;                                   // (ngeom)
  std::set<std::pair<int, int>> excludes_;                         // body pairs, (lower, higher)
  bool degrees_ = true;
  bool autolimits_ = true;
  std::string eulerseq_ = "xyz";
  int body_count_ = 0;
  int geom_count_ = 0;
};

}  // namespace

ArticulatedModel load_mjcf_string(const std::string& xml, const std::string& source_name) {
  return Loader(xml, source_name).load();
}

ArticulatedModel load_mjcf_file(const std::string& path) {
  std::string xml;
  try {
    xml = io::read_text_file(path, io::kMaxModelBytes, "MJCF model");
  } catch (const io::InputFileError& e) {
    throw MjcfError(one_line(e.what()));  // a path may hold a newline
  }
  return Loader(xml, path).load();
}

}  // namespace qmp::sim::mjcf
