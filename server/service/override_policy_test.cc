// The override policy (issue 17, finding 1), including a property test:
// random override documents (fuzzed YAML, numbers at the type limits) never
// crash and always give OK or INVALID_ARGUMENT; what is accepted validates.
#include "server/service/override_policy.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

namespace nerfvins::service {
namespace {

const estimator::EstimatorOptions kBase;

ClientOverrideOptions Allow(std::vector<std::string> keys) {
  ClientOverrideOptions p;
  p.allowed_keys = std::move(keys);
  return p;
}

void ExpectInvalid(const Result<estimator::EstimatorOptions>& r, const std::string& needle) {
  ASSERT_FALSE(r.ok()) << "accepted";
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
  EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
}

TEST(OverridePolicy, KeyMatching) {
  const std::vector<std::string> a = {"tracker.num_features", "msckf.*"};
  EXPECT_TRUE(OverrideKeyAllowed(a, "tracker.num_features"));
  EXPECT_FALSE(OverrideKeyAllowed(a, "tracker.grid_cols"));
  EXPECT_TRUE(OverrideKeyAllowed(a, "msckf.triangulation.max_iterations"));
  EXPECT_FALSE(OverrideKeyAllowed(a, "msckfx.pixel_sigma"));
  EXPECT_TRUE(OverrideKeyAllowed({"*"}, "anything.at.all"));
  EXPECT_FALSE(OverrideKeyAllowed({}, "tracker.num_features"));
}

TEST(OverridePolicy, DefaultListAllowsOnlyCheapKeys) {
  const ClientOverrideOptions def;
  Result<estimator::EstimatorOptions> ok =
      ApplyClientOverrides(kBase, "tracker: {num_features: 120}", def, "o");
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->tracker.num_features, 120);
  // The keys of finding 1 are not on the default list.
  ExpectInvalid(ApplyClientOverrides(kBase, "tracker: {grid_cols: 65536, grid_rows: 65536}", def,
                                     "open.estimator_overrides_yaml"),
                "open.estimator_overrides_yaml: tracker.grid_cols = 65536: clients may not set");
  ExpectInvalid(ApplyClientOverrides(kBase, "tracker: {num_features: 40}", Allow({}), "o"),
                "this server accepts no estimator overrides");
}

TEST(OverridePolicy, RangesNameTheKeyAndTheRange) {
  const ClientOverrideOptions all = Allow({"*"});
  struct Case {
    std::string yaml, needle;
  };
  const std::vector<Case> cases = {
      {"tracker: {grid_cols: 65536}", "tracker.grid_cols must be in [1, 256]"},
      {"tracker: {num_features: 2147483647}", "tracker.num_features must be in [1, 10000]"},
      {"slam: {max_features: 100000}", "slam.max_features must be in [0, 300]"},
      {"state: {max_clones: 100000}", "state.max_clones"},
      {"initializer: {window_s: 1e9}", "initializer.window_s must be in (0, 10]"},
      {"msckf: {triangulation: {max_iterations: 1000000}}",
       "msckf.triangulation.max_iterations must be in [0, 100]"},
      {"propagator: {max_imu_extrapolation_s: 1e18}", "propagator.max_imu_extrapolation_s"},
      {"tracker: {ransac_max_iterations: 1e12}", "tracker.ransac_max_iterations"},
      {"tracker: {num_features: .nan}", "tracker.num_features"},
      {"propagator: {gyro_noise_multiplier: .inf}", "propagator.gyro_noise_multiplier"},
      {"tracker: {num_featurs: 3}", "tracker.num_featurs"},
      {"[1, 2, 3]", "expected a YAML mapping"},
      {"tracker: {num_features: [", "YAML parse error"},
  };
  for (const Case& c : cases)
    ExpectInvalid(ApplyClientOverrides(kBase, c.yaml, all, "o"), c.needle);
}

TEST(OverridePolicy, HostileDocumentsAreBounded) {
  const ClientOverrideOptions all = Allow({"*"});
  ExpectInvalid(ApplyClientOverrides(kBase, std::string(kMaxOverrideBytes + 1, ' '), all, "o"),
                "at most 16384 are accepted");
  // "Billion laughs": aliases multiply the nodes a walk visits.
  std::string laughs = "a: &a {k0: 1, k1: 1, k2: 1, k3: 1, k4: 1, k5: 1, k6: 1, k7: 1}\n";
  char prev = 'a';
  for (char c = 'b'; c <= 'f'; ++c) {
    laughs += std::string(1, c) + ": &" + c + " {";
    for (int k = 0; k < 8; ++k) laughs += (k ? ", k" : "k") + std::to_string(k) + ": *" + prev;
    laughs += "}\n";
    prev = c;
  }
  ExpectInvalid(ApplyClientOverrides(kBase, laughs, all, "o"), "YAML nodes");
  std::string deep = "tracker: ";
  for (int i = 0; i < 200; ++i) deep += "{a: ";
  deep += "1" + std::string(200, '}');
  ExpectInvalid(ApplyClientOverrides(kBase, deep, all, "o"), "nested deeper than");
  ExpectInvalid(ApplyClientOverrides(kBase, "? [a, b]\n: 3\n", all, "o"), "keys must be plain");
  // A long key is echoed capped.
  Result<estimator::EstimatorOptions> r =
      ApplyClientOverrides(kBase, "tracker: {" + std::string(10000, 'k') + ": 1}", Allow({}), "o");
  ASSERT_FALSE(r.ok());
  EXPECT_LT(r.status().message().size(), 600u);
}

// Property test: random documents, fixed seed. Each answer is OK (and then
// the options validate) or INVALID_ARGUMENT; nothing throws or crashes.
TEST(OverridePolicy, RandomDocumentsGiveAStatus) {
  std::mt19937_64 rng(17);
  const std::vector<std::string> sections = {"tracker", "state",       "propagator", "msckf",
                                             "slam",    "initializer", "zupt",       "bogus"};
  const std::vector<std::string> keys = {
      "num_features", "grid_cols",     "grid_rows",       "fast_threshold", "max_clones",
      "max_features", "window_s",      "max_iterations",  "pixel_sigma",    "histogram",
      "gravity",      "max_imu_gap_s", "chi2_multiplier", "enabled",        "triangulation",
      "border_px",    "clahe_tiles",   "pyramid_levels",  "window_size",    "xyz"};
  const std::vector<std::string> values = {"0",
                                           "-1",
                                           "1",
                                           "2147483647",
                                           "-2147483648",
                                           "2147483648",
                                           "9223372036854775807",
                                           "-9223372036854775808",
                                           "18446744073709551616",
                                           "1e308",
                                           "-1e308",
                                           "1e-308",
                                           "4.9e-324",
                                           ".nan",
                                           ".inf",
                                           "-.inf",
                                           "true",
                                           "~",
                                           "''",
                                           "\"\\x00\"",
                                           "[1, 2]",
                                           "{a: 1}",
                                           "0x7fffffff",
                                           "1e400",
                                           "equalize",
                                           "clahe",
                                           "&x 3",
                                           "*x",
                                           "!!binary aGk=",
                                           "65536",
                                           "3.5"};
  const std::string junk = "{}[]:,&*!|>'\"%@`#-? \n\t0123456789abcxyz._";
  int ok = 0, invalid = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    std::string doc;
    const int mode = static_cast<int>(rng() % 4);
    if (mode < 3) {
      const int n = 1 + static_cast<int>(rng() % 4);
      for (int i = 0; i < n; ++i) {
        doc += sections[rng() % sections.size()] + ": {";
        const int m = 1 + static_cast<int>(rng() % 3);
        for (int j = 0; j < m; ++j)
          doc += (j ? ", " : "") + keys[rng() % keys.size()] + ": " + values[rng() % values.size()];
        doc += "}\n";
      }
      if (mode == 2 && !doc.empty()) {  // mutate a few bytes
        for (int k = 0; k < 3; ++k) doc[rng() % doc.size()] = junk[rng() % junk.size()];
      }
    } else {
      const int n = static_cast<int>(rng() % 200);
      for (int i = 0; i < n; ++i) doc += junk[rng() % junk.size()];
    }
    const ClientOverrideOptions policy = (iter % 2) ? Allow({"*"}) : ClientOverrideOptions();
    Result<estimator::EstimatorOptions> r = ApplyClientOverrides(kBase, doc, policy, "o");
    if (r.ok()) {
      ++ok;
      EXPECT_TRUE(r->Validate().ok()) << doc;
    } else {
      ++invalid;
      EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << doc << "\n"
                                                                 << r.status().ToString();
    }
  }
  EXPECT_GT(ok, 20);
  EXPECT_GT(invalid, 1000);
  std::printf("random override documents: %d accepted, %d refused\n", ok, invalid);
}

}  // namespace
}  // namespace nerfvins::service
