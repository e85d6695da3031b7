#include "plugins/renderer_nerf/hash_grid.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <random>
#include <set>
#include <vector>

#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

HashGrid SmallGrid(int levels = 4, int F = 2, int log2_t = 10, int nmin = 4, int nmax = 64) {
  HashGridOptions o;
  o.levels = levels;
  o.features_per_level = F;
  o.log2_table_size = log2_t;
  o.base_resolution = nmin;
  o.max_resolution = nmax;
  auto g = HashGrid::Create(o);
  EXPECT_TRUE(g.ok()) << g.status().ToString();
  std::mt19937_64 rng(11);
  g->Initialize(&rng, 1.0f);  // large values so the derivatives are well conditioned
  return std::move(*g);
}

TEST(HashGrid, LevelLayout) {
  const HashGrid g = SmallGrid(4, 2, 10, 4, 64);
  // N_l = floor(4 * 2^(4/3 l)): 4, 10, 25, 64.
  EXPECT_EQ(g.level(0).resolution, 4);
  EXPECT_EQ(g.level(1).resolution, 10);
  EXPECT_EQ(g.level(2).resolution, 25);
  EXPECT_EQ(g.level(3).resolution, 64);
  EXPECT_TRUE(g.level(0).dense);   // 5^3 = 125 <= 1024
  EXPECT_FALSE(g.level(1).dense);  // 11^3 = 1331 > 1024: hashed
  EXPECT_EQ(g.level(0).size, 125u);
  EXPECT_FALSE(g.level(2).dense);
  EXPECT_EQ(g.level(2).size, 1024u);
  EXPECT_EQ(g.level(1).offset, 125u);
  EXPECT_EQ(g.num_params(), g.num_rows() * 2);
}

TEST(HashGrid, SpatialHashUsesThePrimes) {
  const HashGrid g = SmallGrid(4, 2, 10, 4, 64);
  // Level 3 is hashed: (x * 1 ^ y * 2654435761 ^ z * 805459861) mod 2^10.
  for (uint32_t v : {0u, 1u, 7u, 63u}) {
    const uint32_t expected = (v ^ (2u * 2654435761u) ^ (3u * 805459861u)) & 1023u;
    EXPECT_EQ(g.RowIndex(3, v, 2, 3), expected);
  }
  // Dense level: x + y (N+1) + z (N+1)^2.
  EXPECT_EQ(g.RowIndex(0, 1, 2, 3), 1u + 2u * 5u + 3u * 25u);
}

TEST(HashGrid, InterpolatesExactlyAtVertices) {
  const HashGrid g = SmallGrid();
  // At a vertex of level 0 (x * N integer), the output is that row's features.
  const float x[3] = {0.25f, 0.5f, 0.75f};  // N_0 = 4: vertex (1, 2, 3)
  std::vector<float> out(g.output_dim());
  g.Encode(x, 1, out.data(), g.output_dim());
  const uint32_t row = g.RowIndex(0, 1, 2, 3);
  EXPECT_NEAR(out[0], g.params()[(g.level(0).offset + row) * 2 + 0], 1e-6);
  EXPECT_NEAR(out[1], g.params()[(g.level(0).offset + row) * 2 + 1], 1e-6);
}

TEST(HashGrid, PositionGradientMatchesNumerical) {
  const HashGrid g = SmallGrid();
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(0.05, 0.95);
  // The encoding is trilinear inside a cell and has kinks on the cell
  // boundaries: use points at least 2 % of a cell away from every boundary.
  auto away_from_boundaries = [&](const Eigen::Vector3d& p) {
    for (int l = 0; l < g.num_levels(); ++l)
      for (int a = 0; a < 3; ++a) {
        const double f = p[a] * g.level(l).resolution - std::floor(p[a] * g.level(l).resolution);
        if (f < 0.02 || f > 0.98) return false;
      }
    return true;
  };
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::Vector3d p(u(rng), u(rng), u(rng));
    while (!away_from_boundaries(p)) p = Eigen::Vector3d(u(rng), u(rng), u(rng));
    float xf[3] = {float(p.x()), float(p.y()), float(p.z())};
    std::vector<float> out(g.output_dim()), J(g.output_dim() * 3);
    g.EncodeWithPositionGradient(xf, out.data(), J.data());
    // The encoding is piecewise trilinear: use a step far below a cell (1/64).
    auto f = [&](const Eigen::VectorXd& v) {
      const float q[3] = {float(v[0]), float(v[1]), float(v[2])};
      std::vector<float> o(g.output_dim());
      g.Encode(q, 1, o.data(), g.output_dim());
      Eigen::VectorXd r(g.output_dim());
      for (int i = 0; i < g.output_dim(); ++i) r[i] = o[i];
      return r;
    };
    const Eigen::MatrixXd Jn = testkit::NumericalJacobian(f, p, 1e-4);
    Eigen::MatrixXd Ja(g.output_dim(), 3);
    for (int i = 0; i < g.output_dim(); ++i)
      for (int a = 0; a < 3; ++a) Ja(i, a) = J[i * 3 + a];
    EXPECT_MATRIX_NEAR(Ja, Jn, 2e-2);
    // Encode and EncodeWithPositionGradient agree on the value.
    std::vector<float> o2(g.output_dim());
    g.Encode(xf, 1, o2.data(), g.output_dim());
    for (int i = 0; i < g.output_dim(); ++i) EXPECT_NEAR(out[i], o2[i], 1e-5);
  }
}

// d (G . enc(x)) / d table for a few points against central differences on the
// touched rows; untouched rows have zero gradient and are not listed.
TEST(HashGrid, TableGradientMatchesNumerical) {
  HashGrid g = SmallGrid(3, 2, 10, 4, 32);
  const int n = 3, D = g.output_dim();
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> xyz(3 * n), G(D * n);
  for (auto& v : xyz) v = u(rng);
  for (auto& v : G) v = 2.f * u(rng) - 1.f;
  HashGridGradient grad;
  g.InitGradient(&grad);
  for (int l = 0; l < g.num_levels(); ++l)
    g.AccumulateGradientLevel(l, xyz.data(), G.data(), n, D, &grad);

  std::set<uint64_t> touched_rows;
  for (int l = 0; l < g.num_levels(); ++l) {
    std::set<uint32_t> unique(grad.touched[l].begin(), grad.touched[l].end());
    EXPECT_EQ(unique.size(), grad.touched[l].size()) << "rows listed twice at level " << l;
    EXPECT_LE(grad.touched[l].size(), size_t(8 * n));
    for (uint32_t r : grad.touched[l]) touched_rows.insert(g.level(l).offset + r);
  }
  auto loss = [&](const HashGrid& grid) {
    std::vector<float> out(D * n);
    grid.Encode(xyz.data(), n, out.data(), D);
    double s = 0;
    for (int i = 0; i < D * n; ++i) s += double(G[i]) * out[i];
    return s;
  };
  // Every parameter: numerical derivative (the loss is linear in the table).
  for (uint64_t i = 0; i < g.num_params(); ++i) {
    const float saved = g.params()[i];
    g.params()[i] = saved + 0.5f;
    const double lp = loss(g);
    g.params()[i] = saved - 0.5f;
    const double lm = loss(g);
    g.params()[i] = saved;
    const double numeric = (lp - lm) / 1.0;
    ASSERT_NEAR(grad.grad[i], numeric, 1e-4) << "param " << i;
    if (numeric != 0.0) {
      EXPECT_TRUE(touched_rows.count(i / 2)) << "row of param " << i << " not marked";
    }
  }
}

TEST(HashGrid, SimdEncodingMatchesScalar) {
  for (int log2_t : {10, 19}) {
    const HashGrid g = SmallGrid(6, 2, log2_t, 4, 512);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-0.05f, 1.05f);  // includes clamped points
    for (int n : {1, 7, 8, 9, 100}) {
      std::vector<float> xyz(3 * n), a(g.output_dim() * n), b(g.output_dim() * n);
      for (auto& v : xyz) v = u(rng);
      if (n == 100) xyz[5] = NAN;
      for (int l = 0; l < g.num_levels(); ++l) {
        g.EncodeLevel(l, xyz.data(), n, a.data(), g.output_dim());
        g.EncodeLevelScalar(l, xyz.data(), n, b.data(), g.output_dim());
      }
      for (int i = 0; i < g.output_dim() * n; ++i)
        ASSERT_NEAR(a[i], b[i], 1e-5f) << "n " << n << " i " << i;
    }
  }
}

TEST(HashGrid, HalfTablesMatchFloatWithinHalfPrecision) {
  HashGrid g = SmallGrid(6, 2, 12, 4, 512);
  if (!g.MakeHalfTables()) GTEST_SKIP() << "no F16C on this CPU: half tables are not used";
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const int n = 50;
  std::vector<float> xyz(3 * n), a(g.output_dim() * n), b(g.output_dim() * n);
  for (auto& v : xyz) v = u(rng);
  g.Encode(xyz.data(), n, a.data(), g.output_dim());
  g.EncodeHalf(xyz.data(), n, b.data(), g.output_dim());
  // Table values are in [-1, 1]: half precision keeps ~3 significant digits.
  for (int i = 0; i < g.output_dim() * n; ++i) ASSERT_NEAR(a[i], b[i], 2e-3f) << i;
  g.DropHalfTables();
  g.EncodeHalf(xyz.data(), n, b.data(), g.output_dim());
  for (int i = 0; i < g.output_dim() * n; ++i) ASSERT_EQ(a[i], b[i]) << i;
}

TEST(HashGrid, RejectsBadOptions) {
  HashGridOptions o;
  o.features_per_level = 3;
  EXPECT_FALSE(HashGrid::Create(o).ok());
  o = HashGridOptions();
  o.max_resolution = 8;
  o.base_resolution = 16;
  const auto r = HashGrid::Create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("max_resolution"), std::string::npos);
}

TEST(HashGrid, OutOfCubeInputsAreClamped) {
  const HashGrid g = SmallGrid();
  const float inside[3] = {1.f, 0.f, 1.f}, outside[3] = {1.5f, -2.f, 7.f},
              nan[3] = {NAN, 0.5f, 0.5f};
  std::vector<float> a(g.output_dim()), b(g.output_dim()), c(g.output_dim());
  g.Encode(inside, 1, a.data(), g.output_dim());
  g.Encode(outside, 1, b.data(), g.output_dim());
  g.Encode(nan, 1, c.data(), g.output_dim());  // must not read out of bounds
  for (int i = 0; i < g.output_dim(); ++i) {
    EXPECT_EQ(a[i], b[i]);
    EXPECT_TRUE(std::isfinite(c[i]));
  }
}

}  // namespace
}  // namespace nerfvins::nerf
