// Env family and method names for help text and errors, read off the registries
// (sim/registry.cpp, rl/methods/method.cpp): a new family or method appears here with no edit.
#pragma once

#include <fmt/format.h>

#include <string>

#include "rl/methods/method.hpp"
#include "sim/io/text_file.hpp"
#include "sim/registry.hpp"

namespace qmp::cli {

inline std::string env_names() { return sim::io::join(sim::env_family_names()); }
inline std::string method_names() { return sim::io::join(rl::method_names()); }

// A --help footer: each env family with its description, then the methods.
inline std::string envs_and_methods_footer() {
  std::string s = "Env families (--env):\n";
  for (const sim::EnvFamily& f : sim::env_families()) s += fmt::format("  {:<10} {}\n", f.name, f.description);
  return s + "Methods (--method):\n  " + method_names() + "\n";
}

}  // namespace qmp::cli
