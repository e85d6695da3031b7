#include "plugins/renderer_nerf/mlp.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <random>
#include <vector>

#include "plugins/renderer_nerf/simd_kernels.h"
#include "plugins/renderer_nerf/spherical_harmonics.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

// Loss = sum of G .* out for a fixed random G; its gradient by the backward pass
// against central differences (double-precision evaluation of the float net).
TEST(Mlp, BackwardMatchesNumerical) {
  const Mlp mlp(6, 8, 2, 3);
  const int n = 5;
  std::mt19937_64 rng(4);
  std::vector<float> params(mlp.num_params());
  mlp.Initialize(params.data(), &rng);
  std::normal_distribution<float> g(0.f, 1.f);
  std::vector<float> in(6 * n), G(3 * n);
  for (auto& v : in) v = g(rng);
  for (auto& v : G) v = g(rng);

  auto loss = [&](const std::vector<float>& p, const std::vector<float>& x) {
    std::vector<float> out(3 * n), scratch(mlp.ScratchSize(n));
    mlp.Forward(p.data(), x.data(), n, out.data(), scratch.data());
    double l = 0;
    for (int i = 0; i < 3 * n; ++i) l += double(G[i]) * out[i];
    return l;
  };
  std::vector<float> acts(mlp.ActivationsSize(n)), out(3 * n), d_params(mlp.num_params(), 0.f),
      d_in(6 * n), scratch(mlp.ScratchSize(n));
  mlp.ForwardTrain(params.data(), in.data(), n, acts.data(), out.data());
  mlp.Backward(params.data(), in.data(), acts.data(), G.data(), n, d_params.data(), d_in.data(),
               scratch.data());

  const int P = static_cast<int>(params.size());
  Eigen::VectorXd x(P + 6 * n);
  for (int i = 0; i < P; ++i) x[i] = params[i];
  for (int i = 0; i < 6 * n; ++i) x[P + i] = in[i];
  auto f = [&](const Eigen::VectorXd& v) {
    std::vector<float> p(P), xi(6 * n);
    for (int i = 0; i < P; ++i) p[i] = float(v[i]);
    for (int i = 0; i < 6 * n; ++i) xi[i] = float(v[P + i]);
    Eigen::VectorXd r(1);
    r[0] = loss(p, xi);
    return r;
  };
  const Eigen::MatrixXd J = testkit::NumericalJacobian(f, x, 1e-3);
  Eigen::MatrixXd analytic(1, P + 6 * n);
  for (int i = 0; i < P; ++i) analytic(0, i) = d_params[i];
  for (int i = 0; i < 6 * n; ++i) analytic(0, P + i) = d_in[i];
  EXPECT_MATRIX_NEAR(analytic, J, 5e-3);
}

TEST(Mlp, BackwardAccumulates) {
  const Mlp mlp(4, 8, 1, 2);
  std::mt19937_64 rng(5);
  std::vector<float> params(mlp.num_params());
  mlp.Initialize(params.data(), &rng);
  std::vector<float> in(4 * 3, 0.5f), acts(mlp.ActivationsSize(3)), out(6), d_out(6, 1.f),
      scratch(mlp.ScratchSize(3));
  mlp.ForwardTrain(params.data(), in.data(), 3, acts.data(), out.data());
  std::vector<float> once(mlp.num_params(), 0.f), twice(mlp.num_params(), 0.f);
  mlp.Backward(params.data(), in.data(), acts.data(), d_out.data(), 3, once.data(), nullptr,
               scratch.data());
  mlp.Backward(params.data(), in.data(), acts.data(), d_out.data(), 3, twice.data(), nullptr,
               scratch.data());
  mlp.Backward(params.data(), in.data(), acts.data(), d_out.data(), 3, twice.data(), nullptr,
               scratch.data());
  for (size_t i = 0; i < once.size(); ++i) EXPECT_NEAR(twice[i], 2 * once[i], 1e-5);
}

// The run-time dispatched kernel (AVX2 where available) against Eigen, for the
// shapes the field uses and awkward ones (odd batch sizes, tails).
TEST(SimdKernels, DenseForwardMatchesEigen) {
  std::mt19937 rng(6);
  std::normal_distribution<float> g(0.f, 1.f);
  const int shapes[][2] = {{64, 32}, {16, 64}, {3, 64}, {64, 64}, {8, 16}, {24, 40}, {5, 12}};
  for (const auto& s : shapes) {
    const int M = s[0], K = s[1];
    for (int n : {1, 2, 7, 33, 257}) {
      std::vector<float> W(M * K), X(K * n), Y(M * n), Yref(M * n);
      for (auto& v : W) v = g(rng);
      for (auto& v : X) v = g(rng);
      for (bool relu : {false, true}) {
        DenseForward(W.data(), M, K, X.data(), n, Y.data(), relu);
        DenseForwardGeneric(W.data(), M, K, X.data(), n, Yref.data(), relu);
        for (int i = 0; i < M * n; ++i)
          ASSERT_NEAR(Y[i], Yref[i], 1e-4f * (1 + std::abs(Yref[i])))
              << SimdImplementation() << " M=" << M << " K=" << K << " n=" << n << " relu=" << relu
              << " i=" << i;
      }
    }
  }
}

TEST(SimdKernels, BackwardKernelsMatchEigen) {
  std::mt19937 rng(8);
  std::normal_distribution<float> g(0.f, 1.f);
  const int shapes[][2] = {{64, 32}, {16, 64}, {3, 64}, {64, 64}, {8, 17}, {24, 40}, {5, 12}};
  for (const auto& s : shapes) {
    const int M = s[0], K = s[1];
    for (int n : {1, 3, 64, 129}) {
      std::vector<float> W(M * K), dZ(M * n), A(K * n), dX(K * n), dXref(K * n), dW(M * K),
          dWref(M * K);
      for (auto& v : W) v = g(rng);
      for (auto& v : dZ) v = g(rng);
      for (auto& v : A) v = g(rng);
      for (int i = 0; i < M * K; ++i)
        dW[i] = dWref[i] = g(rng);  // accumulates onto existing values
      DenseBackwardInput(W.data(), M, K, dZ.data(), n, dX.data());
      DenseBackwardInputGeneric(W.data(), M, K, dZ.data(), n, dXref.data());
      DenseAccumulateWeightGrad(dZ.data(), M, A.data(), K, n, dW.data());
      DenseAccumulateWeightGradGeneric(dZ.data(), M, A.data(), K, n, dWref.data());
      for (int i = 0; i < K * n; ++i)
        ASSERT_NEAR(dX[i], dXref[i], 1e-4f * (1 + std::abs(dXref[i])))
            << "dX M=" << M << " K=" << K << " n=" << n;
      for (int i = 0; i < M * K; ++i)
        ASSERT_NEAR(dW[i], dWref[i], 1e-4f * (1 + std::abs(dWref[i])))
            << "dW M=" << M << " K=" << K << " n=" << n;
    }
  }
}

// Orthonormality of the 16 real SH basis functions: a Gauss-Legendre x
// uniform-azimuth quadrature of Y_i Y_j over the sphere gives the identity.
TEST(SphericalHarmonics, Orthonormal) {
  const int n_theta = 24, n_phi = 48;
  // Gauss-Legendre nodes/weights on [-1, 1] by Newton iteration.
  std::vector<double> x(n_theta), w(n_theta);
  for (int i = 0; i < n_theta; ++i) {
    double z = std::cos(M_PI * (i + 0.75) / (n_theta + 0.5)), dp = 0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = z;
      for (int k = 2; k <= n_theta; ++k) {
        const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n_theta * (z * p1 - p0) / (z * z - 1);
      const double dz = p1 / dp;
      z -= dz;
      if (std::abs(dz) < 1e-15) break;
    }
    x[i] = z;
    w[i] = 2 / ((1 - z * z) * dp * dp);
  }
  Eigen::Matrix<double, 16, 16> G = Eigen::Matrix<double, 16, 16>::Zero();
  for (int i = 0; i < n_theta; ++i)
    for (int j = 0; j < n_phi; ++j) {
      const double phi = 2 * M_PI * j / n_phi, z = x[i], r = std::sqrt(1 - z * z);
      float y[16];
      SphericalHarmonics16(float(r * std::cos(phi)), float(r * std::sin(phi)), float(z), y);
      Eigen::Matrix<double, 16, 1> v;
      for (int k = 0; k < 16; ++k) v[k] = y[k];
      G += (w[i] * 2 * M_PI / n_phi) * v * v.transpose();
    }
  EXPECT_MATRIX_NEAR(G, Eigen::MatrixXd::Identity(16, 16), 1e-5);
}

}  // namespace
}  // namespace nerfvins::nerf
