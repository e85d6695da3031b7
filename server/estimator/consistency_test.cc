// Filter consistency on synthetic feature measurements (no images; see
// synthetic.h): the estimator starts from the ground truth perturbed by a
// draw from its initial covariance, and across 20 seeds the average NEES of
// the position and of the orientation (3-dof each, 3 for a perfectly
// consistent estimate) must lie in [1.5, 6]. NV_CONSISTENCY_SECONDS sets the
// run length (12 s in the quick test, 60 s in the slow one).
#include <gtest/gtest.h>

#include <cstdlib>

#include "server/estimator/synthetic.h"
#include "tests/testkit/testkit.h"

#ifndef NV_CONSISTENCY_SECONDS
#define NV_CONSISTENCY_SECONDS 12.0
#endif

namespace nerfvins::estimator {
namespace {

Mat15 InitialCovariance() {
  Vec15 s;
  s << 0.01, 0.01, 0.01, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.002, 0.002, 0.002, 0.03, 0.03, 0.03;
  return s.cwiseProduct(s).asDiagonal();
}

struct NeesSummary {
  double pos = 0, ori = 0, max_err_m = 0;
};

NeesSummary RunSeeds(int seeds, double duration_s, const EstimatorOptions& options) {
  NeesSummary s;
  for (int seed = 1; seed <= seeds; ++seed) {
    SyntheticOptions so;
    so.duration_s = duration_s;
    so.seed = static_cast<uint64_t>(seed);
    const SyntheticDataset data = Synthesize(so);
    auto run = RunOnSynthetic(data, options, InitialCovariance(), 1000 + seed);
    EXPECT_TRUE(run.ok()) << run.status().ToString();
    if (!run.ok()) return s;
    s.pos += run->mean_nees_position / seeds;
    s.ori += run->mean_nees_orientation / seeds;
    for (double e : run->error_position_m) s.max_err_m = std::max(s.max_err_m, e);
    if (std::getenv("NV_VERBOSE")) {
      std::printf("seed %d nees pos %.2f ori %.2f final err %.3f m\n", seed,
                  run->mean_nees_position, run->mean_nees_orientation,
                  run->error_position_m.back());
    }
  }
  return s;
}

void ExpectConsistent(const EstimatorOptions& options, const char* what) {
  const NeesSummary s = RunSeeds(20, NV_CONSISTENCY_SECONDS, options);
  std::printf(
      "%s, %.0f s x 20 seeds: average NEES position %.2f, orientation %.2f, max error %.3f m\n",
      what, NV_CONSISTENCY_SECONDS, s.pos, s.ori, s.max_err_m);
  EXPECT_GE(s.pos, 1.5);
  EXPECT_LE(s.pos, 6.0);
  EXPECT_GE(s.ori, 1.5);
  EXPECT_LE(s.ori, 6.0);
}

TEST(ConsistencyTest, MsckfWithSlamFeatures) {
  ExpectConsistent(EstimatorOptions(), "MSCKF + SLAM");
}

TEST(ConsistencyTest, MsckfOnly) {
  EstimatorOptions o;
  o.slam.max_features = 0;
  ExpectConsistent(o, "MSCKF only");
}

}  // namespace
}  // namespace nerfvins::estimator
