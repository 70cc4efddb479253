// Finite-difference gradient checking in double precision, shared by the test suites.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

namespace qmp::testing {

struct GradCheckResult {
  double max_rel_err = 0;   // max_i |a_i - n_i| / max(|a_i| + |n_i|, floor)
  double norm_rel_err = 0;  // ||a - n|| / ||n||
  size_t worst_index = 0;
};

// Compares `analytic` (d loss / d x) with central differences of `loss` around x. `x` is
// modified during the check and restored.
inline GradCheckResult grad_check(const std::function<double()>& loss, double* x, size_t n, const double* analytic,
                                  double h = 1e-6, double floor = 1e-6) {
  GradCheckResult r;
  double diff2 = 0, num2 = 0;
  for (size_t i = 0; i < n; ++i) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double lp = loss();
    x[i] = x0 - h;
    const double lm = loss();
    x[i] = x0;
    const double num = (lp - lm) / (2 * h);
    const double err = std::abs(num - analytic[i]) / std::max(std::abs(num) + std::abs(analytic[i]), floor);
    if (err > r.max_rel_err) {
      r.max_rel_err = err;
      r.worst_index = i;
    }
    diff2 += (num - analytic[i]) * (num - analytic[i]);
    num2 += num * num;
  }
  r.norm_rel_err = std::sqrt(diff2 / std::max(num2, 1e-300));
  return r;
}

}  // namespace qmp::testing
