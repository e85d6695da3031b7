#include "plugins/descriptor_opencv/opencv_features.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::cvfeatures {

namespace {

/// Smallest image side handed to OpenCV; smaller images give no features
/// (every detector needs a border and a pyramid).
constexpr int kMinSide = 16;

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

Status RangeError(const std::string& key, const std::string& rule, double got) {
  return InvalidArgumentError(key + " must be " + rule + ", got " + Num(got));
}

Status CheckInt(const std::string& key, int v, int lo, int hi) {
  if (v < lo || v > hi)
    return RangeError(key, "in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", v);
  return Status::Ok();
}

/// lo < v <= hi.
Status CheckOpenClosed(const std::string& key, double v, double lo, double hi) {
  if (!(v > lo && v <= hi) || !std::isfinite(v))
    return RangeError(key, "in (" + Num(lo) + ", " + Num(hi) + "]", v);
  return Status::Ok();
}

Result<cv::KAZE::DiffusivityType> ParseDiffusivity(const std::string& key, const std::string& s) {
  if (s == "pm_g1") return cv::KAZE::DIFF_PM_G1;
  if (s == "pm_g2") return cv::KAZE::DIFF_PM_G2;
  if (s == "weickert") return cv::KAZE::DIFF_WEICKERT;
  if (s == "charbonnier") return cv::KAZE::DIFF_CHARBONNIER;
  return InvalidArgumentError(key + " must be pm_g1, pm_g2, weickert or charbonnier, got '" + s +
                              "'");
}

Result<cv::AKAZE::DescriptorType> ParseAkazeDescriptor(const std::string& key,
                                                       const std::string& s) {
  if (s == "mldb") return cv::AKAZE::DESCRIPTOR_MLDB;
  if (s == "mldb_upright") return cv::AKAZE::DESCRIPTOR_MLDB_UPRIGHT;
  if (s == "kaze") return cv::AKAZE::DESCRIPTOR_KAZE;
  if (s == "kaze_upright") return cv::AKAZE::DESCRIPTOR_KAZE_UPRIGHT;
  return InvalidArgumentError(key + " must be mldb, mldb_upright, kaze or kaze_upright, got '" + s +
                              "'");
}

/// OpenCV packs SIFT's octave with the layer (octave | layer << 8 | ...);
/// the octave is the low byte as a signed value (-1 = the upsampled image).
int UnpackSiftOctave(int packed) {
  int octave = packed & 255;
  return octave >= 128 ? octave - 256 : octave;
}

}  // namespace

const char* AlgorithmName(Algorithm algorithm) {
  switch (algorithm) {
    case Algorithm::kOrb:
      return "orb";
    case Algorithm::kAkaze:
      return "akaze";
    case Algorithm::kBrisk:
      return "brisk";
    case Algorithm::kKaze:
      return "kaze";
    case Algorithm::kSift:
      return "sift";
  }
  return "unknown";
}

Result<Algorithm> ParseAlgorithm(const std::string& name) {
  for (Algorithm a :
       {Algorithm::kOrb, Algorithm::kAkaze, Algorithm::kBrisk, Algorithm::kKaze, Algorithm::kSift})
    if (name == AlgorithmName(a)) return a;
  return InvalidArgumentError("unknown OpenCV feature algorithm '" + name +
                              "' (orb, akaze, brisk, kaze, sift)");
}

std::vector<std::string> AllowedKeys(Algorithm algorithm) {
  switch (algorithm) {
    case Algorithm::kOrb:
      return {"max_features", "scale_factor", "n_levels",   "edge_threshold", "first_level",
              "wta_k",        "score_type",   "patch_size", "fast_threshold"};
    case Algorithm::kAkaze:
      return {"max_features", "descriptor_type", "descriptor_size", "descriptor_channels",
              "threshold",    "n_octaves",       "n_octave_layers", "diffusivity"};
    case Algorithm::kBrisk:
      return {"max_features", "threshold", "octaves", "pattern_scale"};
    case Algorithm::kKaze:
      return {"max_features", "extended",        "upright",    "threshold",
              "n_octaves",    "n_octave_layers", "diffusivity"};
    case Algorithm::kSift:
      return {"max_features", "n_octave_layers", "contrast_threshold", "edge_threshold", "sigma"};
  }
  return {};
}

Status FeatureOptions::Validate() const {
  const std::string root = AlgorithmName(algorithm);
  auto key = [&](const char* k) { return root + "." + k; };
  NV_RETURN_IF_ERROR(CheckInt(key("max_features"), max_features, 1, 100000));
  switch (algorithm) {
    case Algorithm::kOrb:
      NV_RETURN_IF_ERROR(CheckOpenClosed(key("scale_factor"), orb.scale_factor, 1.0, 4.0));
      NV_RETURN_IF_ERROR(CheckInt(key("n_levels"), orb.n_levels, 1, 32));
      NV_RETURN_IF_ERROR(CheckInt(key("edge_threshold"), orb.edge_threshold, 0, 256));
      NV_RETURN_IF_ERROR(CheckInt(key("first_level"), orb.first_level, 0, orb.n_levels - 1));
      if (orb.wta_k != 2)
        return InvalidArgumentError(key("wta_k") +
                                    " must be 2 (wta_k 3 and 4 need NORM_HAMMING2, which the "
                                    "plugin ABI does not have), got " +
                                    std::to_string(orb.wta_k));
      if (orb.score_type != "harris" && orb.score_type != "fast")
        return InvalidArgumentError(key("score_type") + " must be harris or fast, got '" +
                                    orb.score_type + "'");
      NV_RETURN_IF_ERROR(CheckInt(key("patch_size"), orb.patch_size, 2, 256));
      NV_RETURN_IF_ERROR(CheckInt(key("fast_threshold"), orb.fast_threshold, 1, 255));
      break;
    case Algorithm::kAkaze: {
      NV_ASSIGN_OR_RETURN(auto type,
                          ParseAkazeDescriptor(key("descriptor_type"), akaze.descriptor_type));
      (void)type;
      NV_RETURN_IF_ERROR(CheckInt(key("descriptor_channels"), akaze.descriptor_channels, 1, 3));
      NV_RETURN_IF_ERROR(CheckInt(key("descriptor_size"), akaze.descriptor_size, 0,
                                  162 * akaze.descriptor_channels));
      NV_RETURN_IF_ERROR(CheckOpenClosed(key("threshold"), akaze.threshold, 0.0, 1.0));
      NV_RETURN_IF_ERROR(CheckInt(key("n_octaves"), akaze.n_octaves, 1, 10));
      NV_RETURN_IF_ERROR(CheckInt(key("n_octave_layers"), akaze.n_octave_layers, 1, 10));
      NV_ASSIGN_OR_RETURN(auto diff, ParseDiffusivity(key("diffusivity"), akaze.diffusivity));
      (void)diff;
      break;
    }
    case Algorithm::kBrisk:
      NV_RETURN_IF_ERROR(CheckInt(key("threshold"), brisk.threshold, 1, 255));
      NV_RETURN_IF_ERROR(CheckInt(key("octaves"), brisk.octaves, 0, 8));
      NV_RETURN_IF_ERROR(CheckOpenClosed(key("pattern_scale"), brisk.pattern_scale, 0.0, 10.0));
      break;
    case Algorithm::kKaze: {
      NV_RETURN_IF_ERROR(CheckOpenClosed(key("threshold"), kaze.threshold, 0.0, 1.0));
      NV_RETURN_IF_ERROR(CheckInt(key("n_octaves"), kaze.n_octaves, 1, 10));
      NV_RETURN_IF_ERROR(CheckInt(key("n_octave_layers"), kaze.n_octave_layers, 1, 10));
      NV_ASSIGN_OR_RETURN(auto diff, ParseDiffusivity(key("diffusivity"), kaze.diffusivity));
      (void)diff;
      break;
    }
    case Algorithm::kSift:
      NV_RETURN_IF_ERROR(CheckInt(key("n_octave_layers"), sift.n_octave_layers, 1, 10));
      NV_RETURN_IF_ERROR(
          CheckOpenClosed(key("contrast_threshold"), sift.contrast_threshold, 0.0, 1.0));
      NV_RETURN_IF_ERROR(CheckOpenClosed(key("edge_threshold"), sift.edge_threshold, 0.0, 100.0));
      NV_RETURN_IF_ERROR(CheckOpenClosed(key("sigma"), sift.sigma, 0.0, 10.0));
      break;
  }
  return Status::Ok();
}

Status ApplyOptionsYaml(const std::string& yaml, FeatureOptions* options) {
  const std::string root = AlgorithmName(options->algorithm);
  NV_ASSIGN_OR_RETURN(YAML::Node node, YamlReader::ParseString(yaml, root + " config"));
  if (node.IsDefined() && !node.IsNull() && !node.IsMap())
    return InvalidArgumentError(root +
                                " config must be a YAML mapping (key: value), e.g. "
                                "'max_features: 500'");
  FeatureOptions o = *options;
  YamlReader r(node, root);
  NV_RETURN_IF_ERROR(r.Get("max_features", &o.max_features));
  switch (o.algorithm) {
    case Algorithm::kOrb:
      NV_RETURN_IF_ERROR(r.Get("scale_factor", &o.orb.scale_factor));
      NV_RETURN_IF_ERROR(r.Get("n_levels", &o.orb.n_levels));
      NV_RETURN_IF_ERROR(r.Get("edge_threshold", &o.orb.edge_threshold));
      NV_RETURN_IF_ERROR(r.Get("first_level", &o.orb.first_level));
      NV_RETURN_IF_ERROR(r.Get("wta_k", &o.orb.wta_k));
      NV_RETURN_IF_ERROR(r.Get("score_type", &o.orb.score_type));
      NV_RETURN_IF_ERROR(r.Get("patch_size", &o.orb.patch_size));
      NV_RETURN_IF_ERROR(r.Get("fast_threshold", &o.orb.fast_threshold));
      break;
    case Algorithm::kAkaze:
      NV_RETURN_IF_ERROR(r.Get("descriptor_type", &o.akaze.descriptor_type));
      NV_RETURN_IF_ERROR(r.Get("descriptor_size", &o.akaze.descriptor_size));
      NV_RETURN_IF_ERROR(r.Get("descriptor_channels", &o.akaze.descriptor_channels));
      NV_RETURN_IF_ERROR(r.Get("threshold", &o.akaze.threshold));
      NV_RETURN_IF_ERROR(r.Get("n_octaves", &o.akaze.n_octaves));
      NV_RETURN_IF_ERROR(r.Get("n_octave_layers", &o.akaze.n_octave_layers));
      NV_RETURN_IF_ERROR(r.Get("diffusivity", &o.akaze.diffusivity));
      break;
    case Algorithm::kBrisk:
      NV_RETURN_IF_ERROR(r.Get("threshold", &o.brisk.threshold));
      NV_RETURN_IF_ERROR(r.Get("octaves", &o.brisk.octaves));
      NV_RETURN_IF_ERROR(r.Get("pattern_scale", &o.brisk.pattern_scale));
      break;
    case Algorithm::kKaze:
      NV_RETURN_IF_ERROR(r.Get("extended", &o.kaze.extended));
      NV_RETURN_IF_ERROR(r.Get("upright", &o.kaze.upright));
      NV_RETURN_IF_ERROR(r.Get("threshold", &o.kaze.threshold));
      NV_RETURN_IF_ERROR(r.Get("n_octaves", &o.kaze.n_octaves));
      NV_RETURN_IF_ERROR(r.Get("n_octave_layers", &o.kaze.n_octave_layers));
      NV_RETURN_IF_ERROR(r.Get("diffusivity", &o.kaze.diffusivity));
      break;
    case Algorithm::kSift:
      NV_RETURN_IF_ERROR(r.Get("n_octave_layers", &o.sift.n_octave_layers));
      NV_RETURN_IF_ERROR(r.Get("contrast_threshold", &o.sift.contrast_threshold));
      NV_RETURN_IF_ERROR(r.Get("edge_threshold", &o.sift.edge_threshold));
      NV_RETURN_IF_ERROR(r.Get("sigma", &o.sift.sigma));
      break;
  }
  Status finish = r.Finish();
  if (!finish.ok()) {
    std::string allowed;
    for (const auto& k : AllowedKeys(o.algorithm)) allowed += (allowed.empty() ? "" : ", ") + k;
    return InvalidArgumentError(finish.message() + " (" + root + " accepts: " + allowed + ")");
  }
  NV_RETURN_IF_ERROR(o.Validate());
  *options = o;
  return Status::Ok();
}

void SelectStrongest(int width, int height, const cv::Mat& mask, int max_features, Features* f) {
  const int n = static_cast<int>(f->keypoints.size());
  std::vector<int> order;
  order.reserve(n);
  for (int i = 0; i < n; ++i) {
    const cv::Point2f& p = f->keypoints[i].pt;
    if (!(p.x >= -0.5f && p.y >= -0.5f && p.x < width - 0.5f && p.y < height - 0.5f)) continue;
    if (!mask.empty()) {
      const int u = std::clamp(static_cast<int>(std::lround(p.x)), 0, width - 1);
      const int v = std::clamp(static_cast<int>(std::lround(p.y)), 0, height - 1);
      if (mask.at<uint8_t>(v, u) == 0) continue;
    }
    order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const cv::KeyPoint& ka = f->keypoints[a];
    const cv::KeyPoint& kb = f->keypoints[b];
    if (ka.response != kb.response) return ka.response > kb.response;
    if (ka.pt.y != kb.pt.y) return ka.pt.y < kb.pt.y;
    return ka.pt.x < kb.pt.x;
  });
  if (max_features > 0 && static_cast<int>(order.size()) > max_features) order.resize(max_features);
  Features out;
  out.norm_type = f->norm_type;
  out.descriptor_type = f->descriptor_type;
  out.descriptor_size = f->descriptor_size;
  out.keypoints.reserve(order.size());
  const bool has_desc = !f->descriptors.empty();
  if (has_desc)
    out.descriptors.create(static_cast<int>(order.size()), f->descriptors.cols,
                           f->descriptors.type());
  for (size_t k = 0; k < order.size(); ++k) {
    out.keypoints.push_back(f->keypoints[order[k]]);
    if (has_desc) f->descriptors.row(order[k]).copyTo(out.descriptors.row(static_cast<int>(k)));
  }
  *f = std::move(out);
}

Result<std::unique_ptr<FeatureExtractor>> FeatureExtractor::Create(const FeatureOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  return std::unique_ptr<FeatureExtractor>(new FeatureExtractor(options));
}

cv::Ptr<cv::Feature2D> FeatureExtractor::Detector(int max_features) {
  const FeatureOptions& o = options_;
  // ORB and SIFT rank and cap inside the detector; the others detect all.
  const bool capped = o.algorithm == Algorithm::kOrb || o.algorithm == Algorithm::kSift;
  if (detector_ && (!capped || detector_cap_ == max_features)) return detector_;
  switch (o.algorithm) {
    case Algorithm::kOrb:
      detector_ =
          cv::ORB::create(max_features, static_cast<float>(o.orb.scale_factor), o.orb.n_levels,
                          o.orb.edge_threshold, o.orb.first_level, o.orb.wta_k,
                          o.orb.score_type == "fast" ? cv::ORB::FAST_SCORE : cv::ORB::HARRIS_SCORE,
                          o.orb.patch_size, o.orb.fast_threshold);
      break;
    case Algorithm::kAkaze:
      detector_ = cv::AKAZE::create(
          *ParseAkazeDescriptor("", o.akaze.descriptor_type), o.akaze.descriptor_size,
          o.akaze.descriptor_channels, static_cast<float>(o.akaze.threshold), o.akaze.n_octaves,
          o.akaze.n_octave_layers, *ParseDiffusivity("", o.akaze.diffusivity));
      break;
    case Algorithm::kBrisk:
      detector_ = cv::BRISK::create(o.brisk.threshold, o.brisk.octaves,
                                    static_cast<float>(o.brisk.pattern_scale));
      break;
    case Algorithm::kKaze:
      detector_ = cv::KAZE::create(
          o.kaze.extended, o.kaze.upright, static_cast<float>(o.kaze.threshold), o.kaze.n_octaves,
          o.kaze.n_octave_layers, *ParseDiffusivity("", o.kaze.diffusivity));
      break;
    case Algorithm::kSift:
      detector_ = cv::SIFT::create(max_features, o.sift.n_octave_layers, o.sift.contrast_threshold,
                                   o.sift.edge_threshold, o.sift.sigma);
      break;
  }
  detector_cap_ = max_features;
  return detector_;
}

Result<Features> FeatureExtractor::Extract(const cv::Mat& gray, const cv::Mat& mask,
                                           int max_features) {
  const char* name = AlgorithmName(options_.algorithm);
  if (gray.empty() || gray.type() != CV_8UC1)
    return InvalidArgumentError(std::string(name) + ": the image must be a non-empty CV_8UC1");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != gray.size()))
    return InvalidArgumentError(std::string(name) + ": the mask must be CV_8UC1 of the image size");
  const int cap = max_features > 0 ? std::min(max_features, 100000) : options_.max_features;
  Features f;
  const bool binary = options_.algorithm == Algorithm::kOrb ||
                      options_.algorithm == Algorithm::kBrisk ||
                      (options_.algorithm == Algorithm::kAkaze &&
                       options_.akaze.descriptor_type.rfind("mldb", 0) == 0);
  f.norm_type = binary ? cv::NORM_HAMMING : cv::NORM_L2;
  const int type = binary ? CV_8U : CV_32F;
  f.descriptor_type = type;
  int descriptor_size = 0;
  try {
    cv::Ptr<cv::Feature2D> det = Detector(cap);
    descriptor_size = det->descriptorSize();
    f.descriptor_size = descriptor_size;
    if (std::min(gray.cols, gray.rows) < kMinSide) return f;
    det->detectAndCompute(gray, mask, f.keypoints, f.descriptors, false);
  } catch (const cv::Exception& e) {
    return InternalError(std::string(name) + ": OpenCV: " + e.what());
  }
  if (f.descriptors.rows != static_cast<int>(f.keypoints.size()))
    return InternalError(std::string(name) + ": OpenCV returned " +
                         std::to_string(f.keypoints.size()) + " keypoints but " +
                         std::to_string(f.descriptors.rows) + " descriptors");
  if (!f.descriptors.empty() &&
      (f.descriptors.type() != type || f.descriptors.cols != descriptor_size))
    return InternalError(std::string(name) + ": unexpected descriptors of type " +
                         std::to_string(f.descriptors.type()) + " with " +
                         std::to_string(f.descriptors.cols) + " columns (expected " +
                         std::to_string(descriptor_size) + ")");
  for (cv::KeyPoint& k : f.keypoints) {
    if (options_.algorithm == Algorithm::kSift) k.octave = UnpackSiftOctave(k.octave);
    if (k.angle < 0.0f || !std::isfinite(k.angle)) {
      k.angle = -1.0f;
    } else {
      k.angle = std::fmod(k.angle, 360.0f);
    }
  }
  SelectStrongest(gray.cols, gray.rows, mask, cap, &f);
  return f;
}

}  // namespace nerfvins::cvfeatures
