#include "rl/methods/method.hpp"

#include <stdexcept>

namespace qmp::rl {

const char* gate_kind_name(GateKind g) {
  switch (g) {
    case GateKind::kOwn: return "own";
    case GateKind::kQSwitch: return "qswitch";
    case GateKind::kUniform: return "uniform";
    case GateKind::kDomain: return "domain";
  }
  return "?";
}

const std::vector<MethodSpec>& methods() {
  using V = NetVariant;
  using G = GateKind;
  static const std::vector<MethodSpec> m = {
      {"separated", V::kSeparate, G::kOwn, false, false},
      {"shared", V::kShared, G::kOwn, false, false},
      {"shared-multihead", V::kMultihead, G::kOwn, false, false},
      {"dnc", V::kSeparate, G::kOwn, true, true},
      {"dnc-reg", V::kSeparate, G::kOwn, true, false},
      {"qmp", V::kSeparate, G::kQSwitch, false, false},
      {"qmp-uniform", V::kSeparate, G::kUniform, false, false},
      {"qmp-domain", V::kSeparate, G::kDomain, false, false},
      {"qmp-multihead", V::kMultihead, G::kQSwitch, false, false},
  };
  return m;
}

const MethodSpec& find_method(const std::string& name) {
  std::string known;
  for (const MethodSpec& m : methods()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + m.name;
  }
  throw std::invalid_argument("unknown method '" + name + "' (expected one of: " + known + ")");
}

}  // namespace qmp::rl
