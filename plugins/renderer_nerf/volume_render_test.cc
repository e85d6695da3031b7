#include "plugins/renderer_nerf/volume_render.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <random>
#include <vector>

#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

struct RaySamples {
  std::vector<float> sigma, rgb, dt, z;
};

RaySamples MakeRay(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  RaySamples r;
  for (int i = 0; i < n; ++i) {
    r.sigma.push_back(30.f * u(rng));
    for (int c = 0; c < 3; ++c) r.rgb.push_back(u(rng));
    r.dt.push_back(0.01f + 0.02f * u(rng));
    r.z.push_back(1.0f + 0.05f * i);
  }
  return r;
}

TEST(VolumeRender, WeightsMatchClosedForm) {
  const RaySamples r = MakeRay(12, 1);
  const float bg[3] = {0.2f, 0.5f, 0.9f};
  const CompositeResult c =
      CompositeRay(r.sigma.data(), r.rgb.data(), r.dt.data(), r.z.data(), 12, bg, 0.0f);
  // Direct evaluation of C = sum T_i alpha_i c_i + T_end bg in double.
  double T = 1.0, C[3] = {0, 0, 0}, depth = 0;
  for (int i = 0; i < 12; ++i) {
    const double alpha = 1.0 - std::exp(-double(r.sigma[i]) * r.dt[i]);
    for (int k = 0; k < 3; ++k) C[k] += T * alpha * r.rgb[3 * i + k];
    depth += T * alpha * r.z[i];
    T *= 1.0 - alpha;
  }
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(c.rgb[k], C[k] + T * bg[k], 1e-5);
  EXPECT_NEAR(c.opacity, 1.0 - T, 1e-5);
  EXPECT_NEAR(c.depth_sum, depth, 1e-5);
  EXPECT_EQ(c.used, 12);
}

TEST(VolumeRender, EarlyTerminationStopsAfterThreshold) {
  std::vector<float> sigma = {1000.f, 1000.f, 1000.f}, rgb = {1, 0, 0, 0, 1, 0, 0, 0, 1},
                     dt = {0.01f, 0.01f, 0.01f};
  const float bg[3] = {0, 0, 0};
  const CompositeResult c =
      CompositeRay(sigma.data(), rgb.data(), dt.data(), nullptr, 3, bg, 1e-2f);
  // alpha = 1 - e^-10: T < 1e-2 after the first sample.
  EXPECT_EQ(c.used, 1);
  EXPECT_NEAR(c.rgb[0], 1.0 - std::exp(-10.0), 1e-6);
  EXPECT_EQ(c.rgb[1], 0.0f);
}

// d C / d (sigma, rgb) against central differences, with and without early termination.
void CheckGradient(float min_T, int n, uint32_t seed) {
  RaySamples r = MakeRay(n, seed);
  const float bg[3] = {0.3f, 0.1f, 0.7f};
  const float d_color[3] = {0.7f, -1.3f, 0.4f};  // d loss / d C
  const CompositeResult fwd =
      CompositeRay(r.sigma.data(), r.rgb.data(), r.dt.data(), nullptr, n, bg, min_T);
  std::vector<float> d_sigma(n), d_rgb(3 * n);
  CompositeRayBackward(r.sigma.data(), r.rgb.data(), r.dt.data(), n, fwd, bg, d_color,
                       d_sigma.data(), d_rgb.data());

  // Parameters x = [sigma; rgb], f(x) = d_color . C(x). The termination index
  // is held fixed (as in training) so the function is smooth.
  const int used = fwd.used;
  auto f = [&](const Eigen::VectorXd& x) {
    std::vector<float> s(n), c(3 * n);
    for (int i = 0; i < n; ++i) s[i] = float(x[i]);
    for (int i = 0; i < 3 * n; ++i) c[i] = float(x[n + i]);
    const CompositeResult o =
        CompositeRay(s.data(), c.data(), r.dt.data(), nullptr, used, bg, 0.0f);
    Eigen::VectorXd v(1);
    v[0] = d_color[0] * o.rgb[0] + d_color[1] * o.rgb[1] + d_color[2] * o.rgb[2];
    return v;
  };
  Eigen::VectorXd x(4 * n);
  for (int i = 0; i < n; ++i) x[i] = r.sigma[i];
  for (int i = 0; i < 3 * n; ++i) x[n + i] = r.rgb[i];
  const Eigen::MatrixXd J = testkit::NumericalJacobian(f, x, 1e-3);
  Eigen::MatrixXd analytic(1, 4 * n);
  for (int i = 0; i < n; ++i) analytic(0, i) = d_sigma[i];
  for (int i = 0; i < 3 * n; ++i) analytic(0, n + i) = d_rgb[i];
  EXPECT_MATRIX_NEAR(analytic, J, 2e-3);
  for (int i = used; i < n; ++i) EXPECT_EQ(d_sigma[i], 0.0f);
}

TEST(VolumeRender, GradientMatchesNumerical) { CheckGradient(0.0f, 10, 2); }
TEST(VolumeRender, GradientWithEarlyTermination) {
  RaySamples r = MakeRay(20, 3);
  const float bg[3] = {0, 0, 0};
  const CompositeResult c =
      CompositeRay(r.sigma.data(), r.rgb.data(), r.dt.data(), nullptr, 20, bg, 0.05f);
  ASSERT_LT(c.used, 20) << "the test ray must terminate early";
  CheckGradient(0.05f, 20, 3);
}

TEST(VolumeRender, DistortionLossValueAndGradient) {
  RaySamples r = MakeRay(12, 7);
  std::vector<float> t(12);
  float acc = 0.2f;
  for (int i = 0; i < 12; ++i) {
    t[i] = acc;
    acc += r.dt[i];
  }
  std::vector<float> d_sigma(12, 0.0f);
  const float L = DistortionLoss(r.sigma.data(), t.data(), r.dt.data(), 12, 1.0f, d_sigma.data());
  // Direct O(n^2) evaluation.
  double T = 1, ref = 0;
  std::vector<double> w(12), m(12);
  for (int i = 0; i < 12; ++i) {
    const double a = 1 - std::exp(-double(r.sigma[i]) * r.dt[i]);
    w[i] = T * a;
    T *= 1 - a;
    m[i] = t[i] + 0.5 * r.dt[i];
  }
  for (int i = 0; i < 12; ++i) {
    for (int j = 0; j < 12; ++j) ref += w[i] * w[j] * std::abs(m[i] - m[j]);
    ref += w[i] * w[i] * r.dt[i] / 3.0;
  }
  EXPECT_NEAR(L, ref, 1e-6);
  auto f = [&](const Eigen::VectorXd& x) {
    std::vector<float> s(12), dummy(12, 0.0f);
    for (int i = 0; i < 12; ++i) s[i] = float(x[i]);
    Eigen::VectorXd v(1);
    v[0] = DistortionLoss(s.data(), t.data(), r.dt.data(), 12, 1.0f, dummy.data());
    return v;
  };
  Eigen::VectorXd x(12);
  for (int i = 0; i < 12; ++i) x[i] = r.sigma[i];
  const Eigen::MatrixXd J = testkit::NumericalJacobian(f, x, 1e-3);
  Eigen::MatrixXd analytic(1, 12);
  for (int i = 0; i < 12; ++i) analytic(0, i) = d_sigma[i];
  EXPECT_MATRIX_NEAR(analytic, J, 1e-5);
  // Concentrated weights cost less than the same opacity spread out.
  std::vector<float> spread(12, 3.0f), peak(12, 0.0f), g(12);
  std::vector<float> udt(12, 0.02f), ut(12);
  for (int i = 0; i < 12; ++i) ut[i] = 0.02f * i;
  peak[6] = 3.0f * 12;  // the same optical depth in one interval
  EXPECT_LT(DistortionLoss(peak.data(), ut.data(), udt.data(), 12, 1.0f, g.data()),
            DistortionLoss(spread.data(), ut.data(), udt.data(), 12, 1.0f, g.data()));
}

}  // namespace
}  // namespace nerfvins::nerf
