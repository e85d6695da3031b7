#include "server/estimator/chi2.h"

#include <cmath>
#include <limits>

namespace nerfvins::estimator {

double RegularizedLowerGamma(double a, double x) {
  if (!(a > 0) || !(x >= 0) || !std::isfinite(a)) return std::numeric_limits<double>::quiet_NaN();
  if (x == 0) return 0.0;
  if (std::isinf(x)) return 1.0;
  const double log_prefix = a * std::log(x) - x - std::lgamma(a);
  if (x < a + 1.0) {
    // Series: P = x^a e^-x / Gamma(a+1) * sum_n x^n / ((a+1)...(a+n)).
    double term = 1.0 / a, sum = term, ap = a;
    for (int n = 0; n < 10000; ++n) {
      ap += 1.0;
      term *= x / ap;
      sum += term;
      if (std::fabs(term) < std::fabs(sum) * 1e-16) break;
    }
    return std::min(1.0, sum * std::exp(log_prefix));
  }
  // Continued fraction for Q (modified Lentz): Q = x^a e^-x / Gamma(a) *
  // 1/(x+1-a- 1(1-a)/(x+3-a- 2(2-a)/(x+5-a- ...))).
  const double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::fabs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::fabs(delta - 1.0) < 1e-16) break;
  }
  return std::max(0.0, 1.0 - std::exp(log_prefix) * h);
}

double Chi2Cdf(int dof, double x) {
  if (dof < 1) return std::numeric_limits<double>::quiet_NaN();
  if (x <= 0) return 0.0;
  return RegularizedLowerGamma(0.5 * dof, 0.5 * x);
}

double Chi2Quantile(int dof, double p) {
  if (dof < 1 || !(p > 0.0) || !(p < 1.0)) return std::numeric_limits<double>::quiet_NaN();
  double lo = 0.0, hi = dof + 10.0 * std::sqrt(2.0 * dof) + 10.0;
  while (Chi2Cdf(dof, hi) < p) {
    lo = hi;
    hi *= 2.0;
  }
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (Chi2Cdf(dof, mid) < p) {
      lo = mid;
    } else {
      hi = mid;
    }
    if (hi - lo <= 1e-12 * hi) break;
  }
  return 0.5 * (lo + hi);
}

double Chi2Table::Quantile(int dof) {
  if (dof < 1) return std::numeric_limits<double>::quiet_NaN();
  if (static_cast<size_t>(dof) >= cache_.size()) cache_.resize(dof + 1, 0.0);
  if (cache_[dof] == 0.0) cache_[dof] = Chi2Quantile(dof, p_);
  return cache_[dof];
}

}  // namespace nerfvins::estimator
