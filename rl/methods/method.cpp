#include "rl/methods/method.hpp"

#include <stdexcept>

#include "sim/io/text_file.hpp"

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

std::vector<std::string> method_names() {
  std::vector<std::string> names;
  for (const MethodSpec& m : methods()) names.push_back(m.name);
  return names;
}

const MethodSpec& find_method(const std::string& name) {
  for (const MethodSpec& m : methods())
    if (m.name == name) return m;
  throw std::invalid_argument("unknown method '" + name + "' (expected one of: " + sim::io::join(method_names()) + ")");
}

}  // namespace qmp::rl
