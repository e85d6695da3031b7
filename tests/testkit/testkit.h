// Test helpers shared by every test binary (linked by nerfvins_add_test).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <functional>
#include <sstream>
#include <string>

namespace nerfvins::testkit {

/// ../shared, or $NERFVINS_SHARED_DIR when set.
std::string SharedDir();
/// SharedDir()/rel if it exists, else "" (the caller skips loudly).
std::string SharedPath(const std::string& rel);
/// The repository root.
std::string SourceDir();
/// build/bin and build/lib/nerfvins/plugins of this build tree.
std::string BinDir();
std::string PluginDir();
/// A fresh, empty temporary directory unique to this test (removed at exit
/// unless NERFVINS_KEEP_TEST_OUTPUT is set).
std::string MakeTempDir(const std::string& tag);

/// Central-difference Jacobian of f: R^n -> R^m at x (step h).
Eigen::MatrixXd NumericalJacobian(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                  const Eigen::VectorXd& x, double h = 1e-6);

/// Compares two matrices elementwise within an absolute tolerance and prints
/// both (and their difference) on failure.
::testing::AssertionResult MatrixNear(const char* a_expr, const char* b_expr, const char* tol_expr,
                                      const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                      double tol);

}  // namespace nerfvins::testkit

#define EXPECT_MATRIX_NEAR(a, b, tol) \
  EXPECT_PRED_FORMAT3(::nerfvins::testkit::MatrixNear, (a), (b), (tol))
#define ASSERT_MATRIX_NEAR(a, b, tol) \
  ASSERT_PRED_FORMAT3(::nerfvins::testkit::MatrixNear, (a), (b), (tol))

/// Skips the test loudly when a file or folder of ../shared is missing. Binds
/// `var` to the absolute path otherwise.
#define NV_REQUIRE_SHARED(var, rel)                                                \
  const std::string var = ::nerfvins::testkit::SharedPath(rel);                    \
  if (var.empty()) {                                                               \
    GTEST_SKIP() << "SKIPPED: shared test data '" << (rel) << "' not found under " \
                 << ::nerfvins::testkit::SharedDir()                               \
                 << " (set NERFVINS_SHARED_DIR to the shared/ folder)";            \
  }
