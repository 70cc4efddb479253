// The fuzz driver's side of a target. A target is one file defining the libFuzzer entry point
//   extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
// that feeds the bytes to one parser and returns 0. Anything but the parser's own named error
// is a finding: let other exceptions escape, and call qmp::fuzz::fail for a broken invariant.
// The same file builds under libFuzzer (clang -fsanitize=fuzzer) unchanged, with a no-op
// note_outcome; tests/fuzz/driver/fuzz_driver.cpp is the deterministic driver CI runs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace qmp::fuzz {

// Tells the driver how this input ended ("loaded", or the error's message). Inputs that end in
// an outcome not seen before join the mutation pool: without coverage instrumentation, a new
// error message is the cheap sign that an input reached new code. Digits and quoted values are
// ignored, so "line 3" and "line 4" are one outcome.
void note_outcome(std::string_view outcome);

// A broken invariant of the target (e.g. an error message spanning two lines): prints `what`
// and aborts, so the driver saves the input.
[[noreturn]] void fail(std::string_view what);

// Fails unless `message` is one line (the boundary's rule: errors never span lines).
void expect_one_line(std::string_view message);

}  // namespace qmp::fuzz
