#include "tests/testkit/testkit.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <vector>

namespace fs = std::filesystem;

namespace nerfvins::testkit {

std::string SourceDir() { return NERFVINS_SOURCE_DIR; }

std::string SharedDir() {
  if (const char* env = std::getenv("NERFVINS_SHARED_DIR"); env && *env) return env;
  return (fs::path(NERFVINS_SOURCE_DIR) / ".." / "shared").lexically_normal().string();
}

std::string SharedPath(const std::string& rel) {
  const fs::path p = fs::path(SharedDir()) / rel;
  std::error_code ec;
  return fs::exists(p, ec) ? p.string() : std::string();
}

std::string BinDir() { return NERFVINS_BUILD_BIN_DIR; }
std::string PluginDir() { return NERFVINS_BUILD_PLUGIN_DIR; }

namespace {
struct TempDirs {
  std::mutex mu;
  std::vector<fs::path> dirs;
  ~TempDirs() {
    if (std::getenv("NERFVINS_KEEP_TEST_OUTPUT")) return;
    std::error_code ec;
    for (const auto& d : dirs) fs::remove_all(d, ec);
  }
};
TempDirs& Temps() {
  static TempDirs t;
  return t;
}
}  // namespace

std::string MakeTempDir(const std::string& tag) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = tag;
  if (info) name = std::string(info->test_suite_name()) + "." + info->name() + "." + tag;
  for (char& c : name)
    if (c == '/') c = '_';
  const fs::path base = fs::temp_directory_path() / ("nerfvins_test_" + std::to_string(::getpid()));
  const fs::path dir = base / name;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  std::lock_guard<std::mutex> lock(Temps().mu);
  if (Temps().dirs.empty() || Temps().dirs.front() != base)
    Temps().dirs.insert(Temps().dirs.begin(), base);
  return dir.string();
}

Eigen::MatrixXd NumericalJacobian(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                  const Eigen::VectorXd& x, double h) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (int i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    J.col(i) = (f(xp) - f(xm)) / (2.0 * h);
  }
  return J;
}

::testing::AssertionResult MatrixNear(const char* a_expr, const char* b_expr, const char*,
                                      const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                      double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure()
           << a_expr << " is " << a.rows() << "x" << a.cols() << " but " << b_expr << " is "
           << b.rows() << "x" << b.cols();
  }
  const double err = (a - b).cwiseAbs().maxCoeff();
  if (err <= tol && a.allFinite() && b.allFinite()) return ::testing::AssertionSuccess();
  Eigen::IOFormat fmt(6, 0, ", ", "\n", "  [", "]");
  return ::testing::AssertionFailure()
         << "max |" << a_expr << " - " << b_expr << "| = " << err << " > " << tol << "\n"
         << a_expr << " =\n"
         << a.format(fmt) << "\n"
         << b_expr << " =\n"
         << b.format(fmt) << "\ndifference =\n"
         << (a - b).format(fmt);
}

}  // namespace nerfvins::testkit
