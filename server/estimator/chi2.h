// Chi-squared quantiles for the measurement gates.
//
// The chi^2 CDF with k degrees of freedom is the regularized lower incomplete
// gamma function, F_k(x) = P(k/2, x/2). P(a, x) is evaluated by its power
// series for x < a + 1 and by the Lentz continued fraction of Q = 1 - P
// otherwise (Abramowitz & Stegun 6.5.29 and 6.5.31); the quantile F_k^-1(p)
// by bisection on a bracket that is widened until it holds the root, to a
// relative tolerance of 1e-12.
#pragma once

#include <vector>

namespace nerfvins::estimator {

/// P(a, x) for a > 0, x >= 0. NaN for invalid arguments.
double RegularizedLowerGamma(double a, double x);

/// F_k(x) = P(k/2, x/2).
double Chi2Cdf(int dof, double x);

/// The x with F_k(x) = p, for dof >= 1 and 0 < p < 1 (NaN otherwise).
double Chi2Quantile(int dof, double p);

/// A cache of Chi2Quantile(dof, p) for one p; entries are computed on first
/// use. Not thread-safe (one per estimator).
class Chi2Table {
 public:
  explicit Chi2Table(double p = 0.95) : p_(p) {}
  double p() const { return p_; }
  double Quantile(int dof);

 private:
  double p_;
  std::vector<double> cache_;  // index dof; 0 = not computed yet
};

}  // namespace nerfvins::estimator
