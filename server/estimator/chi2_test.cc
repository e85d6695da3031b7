#include "server/estimator/chi2.h"

#include <gtest/gtest.h>

#include <cmath>

namespace nerfvins::estimator {
namespace {

TEST(Chi2Test, QuantilesMatchTables) {
  // Reference values (e.g. NIST/SEMATECH handbook, table of chi^2 critical values).
  EXPECT_NEAR(Chi2Quantile(1, 0.95), 3.841459, 1e-5);
  EXPECT_NEAR(Chi2Quantile(2, 0.95), 5.991465, 1e-5);
  EXPECT_NEAR(Chi2Quantile(3, 0.95), 7.814728, 1e-5);
  EXPECT_NEAR(Chi2Quantile(10, 0.95), 18.307038, 1e-5);
  EXPECT_NEAR(Chi2Quantile(30, 0.95), 43.772972, 1e-5);
  EXPECT_NEAR(Chi2Quantile(100, 0.95), 124.342113, 1e-4);
  EXPECT_NEAR(Chi2Quantile(5, 0.01), 0.554298, 1e-5);
  EXPECT_NEAR(Chi2Quantile(500, 0.95), 553.126770, 1e-3);
}

TEST(Chi2Test, CdfProperties) {
  EXPECT_NEAR(Chi2Cdf(2, 2.0), 1.0 - std::exp(-1.0), 1e-14);  // dof 2 is exponential
  EXPECT_NEAR(Chi2Cdf(1, 1.0), std::erf(1.0 / std::sqrt(2.0)), 1e-13);
  EXPECT_EQ(Chi2Cdf(3, 0.0), 0.0);
  EXPECT_TRUE(std::isnan(Chi2Quantile(0, 0.95)));
  EXPECT_TRUE(std::isnan(Chi2Quantile(3, 1.0)));
  for (int k : {1, 4, 17, 80, 300}) {
    const double x = Chi2Quantile(k, 0.95);
    EXPECT_NEAR(Chi2Cdf(k, x), 0.95, 1e-10) << k;
  }
}

TEST(Chi2Test, TableCachesQuantiles) {
  Chi2Table table(0.95);
  EXPECT_NEAR(table.Quantile(3), 7.814728, 1e-5);
  EXPECT_NEAR(table.Quantile(3), 7.814728, 1e-5);
  EXPECT_NEAR(table.Quantile(1), 3.841459, 1e-5);
  EXPECT_TRUE(std::isnan(table.Quantile(0)));
}

}  // namespace
}  // namespace nerfvins::estimator
