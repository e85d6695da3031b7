// The OpenCV feature detectors + descriptors behind the descriptor plugins
// orb, akaze, brisk, kaze and sift (one .so per name, see plugin.cc and
// README.md). The algorithm is fixed by the plugin; its YAML config sets the
// OpenCV parameters that matter, keys 1:1 onto the structs below.
//
// Detection runs on 8-bit grey (RGB input is converted with the ITU-R BT.601
// weights of cv::COLOR_RGB2GRAY). The result keeps at most `max_features`
// keypoints, the strongest by detector response (ties: smaller y, then
// smaller x), only where the mask (if any) is non-zero at the keypoint's
// nearest pixel, and only inside the image (-0.5 <= x < width - 0.5).
//
// Descriptor types: ORB (32 B), BRISK (64 B) and AKAZE with an MLDB
// descriptor (61 B at full size) are binary (CV_8U, Hamming); KAZE (64 or 128
// floats), AKAZE with a KAZE descriptor (64 floats) and SIFT (128 floats) are
// CV_32F with the L2 norm.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins::cvfeatures {

enum class Algorithm { kOrb, kAkaze, kBrisk, kKaze, kSift };

/// "orb" | "akaze" | "brisk" | "kaze" | "sift".
const char* AlgorithmName(Algorithm algorithm);
Result<Algorithm> ParseAlgorithm(const std::string& name);

/// cv::ORB (Rublee et al. 2011).
struct OrbOptions {
  double scale_factor = 1.2;  ///< pyramid decimation ratio, (1, 4]
  int n_levels = 8;           ///< pyramid levels, [1, 32]
  int edge_threshold = 31;    ///< border where no features are detected, px, [0, 256]
  int first_level = 0;        ///< pyramid level of the source image, [0, n_levels)
  int wta_k = 2;              ///< points per BRIEF comparison; only 2 (Hamming) is supported
  std::string score_type = "harris";  ///< keypoint ranking: "harris" | "fast"
  int patch_size = 31;                ///< oriented BRIEF patch, px, [2, 256]
  int fast_threshold = 20;            ///< FAST threshold, grey levels, [1, 255]
};

/// cv::AKAZE (Alcantarilla et al. 2013).
struct AkazeOptions {
  /// "mldb" | "mldb_upright" (binary, Hamming) | "kaze" | "kaze_upright" (float, L2).
  std::string descriptor_type = "mldb";
  int descriptor_size = 0;      ///< MLDB bits, 0 = full (162 * channels), [0, 162 * channels]
  int descriptor_channels = 3;  ///< MLDB channels, [1, 3]
  double threshold = 0.001;     ///< detector response threshold, (0, 1]
  int n_octaves = 4;            ///< [1, 10]
  int n_octave_layers = 4;      ///< sublevels per octave, [1, 10]
  /// "pm_g1" | "pm_g2" | "weickert" | "charbonnier".
  std::string diffusivity = "pm_g2";
};

/// cv::BRISK (Leutenegger et al. 2011).
struct BriskOptions {
  int threshold = 30;          ///< AGAST threshold, grey levels, [1, 255]
  int octaves = 3;             ///< detection octaves, [0, 8]
  double pattern_scale = 1.0;  ///< sampling pattern scale, (0, 10]
};

/// cv::KAZE (Alcantarilla et al. 2012).
struct KazeOptions {
  bool extended = false;              ///< 128-float descriptor instead of 64
  bool upright = false;               ///< no orientation (not rotation invariant)
  double threshold = 0.001;           ///< detector response threshold, (0, 1]
  int n_octaves = 4;                  ///< [1, 10]
  int n_octave_layers = 4;            ///< [1, 10]
  std::string diffusivity = "pm_g2";  ///< as AkazeOptions::diffusivity
};

/// cv::SIFT (Lowe 2004). The feature count comes from max_features.
struct SiftOptions {
  int n_octave_layers = 3;           ///< layers per octave, [1, 10]
  double contrast_threshold = 0.04;  ///< (0, 1]; divided by n_octave_layers inside OpenCV
  double edge_threshold = 10.0;      ///< principal-curvature ratio limit, (0, 100]
  double sigma = 1.6;                ///< Gaussian of octave 0, px, (0, 10]
};

struct FeatureOptions {
  Algorithm algorithm = Algorithm::kOrb;
  /// Features kept when detect_describe is called with max_features <= 0,
  /// [1, 100000].
  int max_features = 1000;
  OrbOptions orb;
  AkazeOptions akaze;
  BriskOptions brisk;
  KazeOptions kaze;
  SiftOptions sift;

  /// Checks the common keys and those of `algorithm`. Messages name the key
  /// path with the algorithm as root: "orb.n_levels must be in [1, 32], got 0".
  Status Validate() const;
};

/// The keys accepted for an algorithm (for messages and docs).
std::vector<std::string> AllowedKeys(Algorithm algorithm);

/// Applies a YAML mapping (keys: max_features + the keys of
/// options->algorithm) on top of *options. "" or null keeps everything.
/// Unknown keys, wrong types and invalid values are INVALID_ARGUMENT naming
/// the key path; on error *options is unchanged.
Status ApplyOptionsYaml(const std::string& yaml, FeatureOptions* options);

/// Output of one extraction.
struct Features {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;      ///< one continuous row per keypoint, CV_8U or CV_32F
  int norm_type = 0;        ///< cv::NORM_HAMMING or cv::NORM_L2
  int descriptor_type = 0;  ///< CV_8U or CV_32F (also when there are no keypoints)
  int descriptor_size = 0;  ///< bytes (CV_8U) or floats (CV_32F) per descriptor
};

/// Keeps the strongest `max_features` (stable: ties by y, then x) that lie
/// inside a width x height image and where `mask` (empty or CV_8UC1) allows.
/// Reorders keypoints and descriptor rows together.
void SelectStrongest(int width, int height, const cv::Mat& mask, int max_features,
                     Features* features);

/// One configured detector. Not thread-safe (one caller at a time).
class FeatureExtractor {
 public:
  /// Validates the options (INVALID_ARGUMENT naming the key).
  static Result<std::unique_ptr<FeatureExtractor>> Create(const FeatureOptions& options);

  const FeatureOptions& options() const { return options_; }

  /// gray: CV_8UC1 (any size, possibly a view); mask: empty or CV_8UC1 of the
  /// same size; max_features <= 0 uses options().max_features. Images too
  /// small for the algorithm's pyramid give no features (not an error).
  /// OpenCV errors are returned as INTERNAL.
  Result<Features> Extract(const cv::Mat& gray, const cv::Mat& mask, int max_features);

 private:
  explicit FeatureExtractor(const FeatureOptions& options) : options_(options) {}
  cv::Ptr<cv::Feature2D> Detector(int max_features);

  FeatureOptions options_;
  cv::Ptr<cv::Feature2D> detector_;
  int detector_cap_ = -1;  // max_features the detector was created for (orb, sift)
};

}  // namespace nerfvins::cvfeatures
