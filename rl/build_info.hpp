// The build's provenance, for the records runs and sweeps keep (summary.json, sweep.json).
#pragma once

namespace qmp::rl {

// `git describe --always --dirty --abbrev=12` of the source tree at the last build ("-dirty":
// uncommitted changes; "unknown": not built from a git checkout). Taken at every build, not
// only when cmake configures (tools/cmake/build_commit.cmake).
const char* build_commit();

}  // namespace qmp::rl
