// A method is a combination of three choices, not a new trainer (ARCHITECTURE.md):
//   network variant (separate / shared / multihead) x behaviour gate x extra actor-loss terms.
#pragma once

#include <string>
#include <vector>

#include "rl/network.hpp"

namespace qmp::rl {

enum class GateKind {
  kOwn,      // instance of task i acts with pi_i
  kQSwitch,  // QMP: argmax_j Q_i(s, a_j), a_j ~ pi_j(s)
  kUniform,  // QMP-Uniform: j ~ U{0..T-1}
  kDomain,   // QMP-Domain: j ~ fixed weights w_i (domain knowledge)
};
const char* gate_kind_name(GateKind g);

struct MethodSpec {
  std::string name;
  NetVariant variant = NetVariant::kSeparate;
  GateKind gate = GateKind::kOwn;
  bool dnc_kl = false;       // DnC's KL(pi_j || pi_i) actor-loss term
  bool dnc_distill = false;  // DnC's periodic distillation into a central policy + reset
  bool mixture() const { return gate != GateKind::kOwn; }
};

// Throws std::invalid_argument naming the method and listing the known ones.
const MethodSpec& find_method(const std::string& name);
const std::vector<MethodSpec>& methods();
// The methods' names, in the table's order: what config validation, errors and help list.
std::vector<std::string> method_names();

}  // namespace qmp::rl
