#include "plugins/descriptor_xfeat/xfeat_extractor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::xfeat {

namespace {

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::string Shape(const cv::Mat& m) {
  std::string s;
  for (int d = 0; d < m.dims; ++d) s += (d ? "x" : "") + std::to_string(m.size[d]);
  return s.empty() ? "empty" : s;
}

}  // namespace

Status XfeatOptions::Validate() const {
  if (model.empty())
    return InvalidArgumentError(
        "xfeat.model is required: the path of the XFeat ONNX file (e.g. "
        "../shared/models/xfeat/xfeat.onnx)");
  if (input_size < 64 || input_size > 2048 || input_size % 32 != 0)
    return InvalidArgumentError("xfeat.input_size must be a multiple of 32 in [64, 2048], got " +
                                std::to_string(input_size));
  if (max_features < 1 || max_features > 100000)
    return InvalidArgumentError("xfeat.max_features must be in [1, 100000], got " +
                                std::to_string(max_features));
  if (!(detection_threshold >= 0.0 && detection_threshold < 1.0))
    return InvalidArgumentError("xfeat.detection_threshold must be in [0, 1), got " +
                                Num(detection_threshold));
  if (nms_radius < 0 || nms_radius > 16)
    return InvalidArgumentError("xfeat.nms_radius must be in [0, 16], got " +
                                std::to_string(nms_radius));
  if (!(border_px >= 0.0 && border_px <= 256.0))
    return InvalidArgumentError("xfeat.border_px must be in [0, 256], got " + Num(border_px));
  if (padding != "reflect" && padding != "mean")
    return InvalidArgumentError("xfeat.padding must be reflect or mean, got '" + padding + "'");
  return Status::Ok();
}

Status ApplyOptionsYaml(const std::string& yaml, XfeatOptions* options) {
  NV_ASSIGN_OR_RETURN(YAML::Node node, YamlReader::ParseString(yaml, "xfeat config"));
  if (node.IsDefined() && !node.IsNull() && !node.IsMap())
    return InvalidArgumentError(
        "xfeat config must be a YAML mapping (key: value), e.g. "
        "'model: /path/xfeat.onnx'");
  XfeatOptions o = *options;
  YamlReader r(node, "xfeat");
  NV_RETURN_IF_ERROR(r.Get("model", &o.model));
  NV_RETURN_IF_ERROR(r.Get("input_size", &o.input_size));
  NV_RETURN_IF_ERROR(r.Get("max_features", &o.max_features));
  NV_RETURN_IF_ERROR(r.Get("detection_threshold", &o.detection_threshold));
  NV_RETURN_IF_ERROR(r.Get("nms_radius", &o.nms_radius));
  NV_RETURN_IF_ERROR(r.Get("use_reliability", &o.use_reliability));
  NV_RETURN_IF_ERROR(r.Get("border_px", &o.border_px));
  NV_RETURN_IF_ERROR(r.Get("padding", &o.padding));
  Status finish = r.Finish();
  if (!finish.ok())
    return InvalidArgumentError(finish.message() +
                                " (xfeat accepts: model, input_size, max_features, "
                                "detection_threshold, nms_radius, use_reliability, border_px, "
                                "padding)");
  NV_RETURN_IF_ERROR(o.Validate());
  *options = o;
  return Status::Ok();
}

Result<std::unique_ptr<XfeatExtractor>> XfeatExtractor::Create(const XfeatOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  std::error_code ec;
  if (!std::filesystem::is_regular_file(options.model, ec))
    return NotFoundError("xfeat.model: ONNX file '" + options.model + "' not found");
  std::unique_ptr<XfeatExtractor> x(new XfeatExtractor(options));
  try {
    x->net_ = cv::dnn::readNetFromONNX(options.model);
  } catch (const cv::Exception& e) {
    return InvalidArgumentError("xfeat.model: cannot load ONNX file '" + options.model +
                                "': " + e.what());
  }
  if (x->net_.empty())
    return InvalidArgumentError("xfeat.model: OpenCV read no network from '" + options.model + "'");
  x->net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  x->net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  x->output_names_ = x->net_.getUnconnectedOutLayersNames();
  // Dry run: checks the input size and the three outputs.
  const cv::Mat blank(options.input_size, options.input_size, CV_32FC1, cv::Scalar(0.5));
  Result<Outputs> out = x->Forward(blank);
  if (!out.ok())
    return InvalidArgumentError("xfeat.model '" + options.model +
                                "' is not a usable XFeat network: " + out.status().message());
  return x;
}

bool XfeatExtractor::UpdateOptions(const XfeatOptions& options) {
  if (options.model != options_.model || options.input_size != options_.input_size) return false;
  options_ = options;
  return true;
}

Result<XfeatExtractor::Outputs> XfeatExtractor::Forward(const cv::Mat& input) {
  const int S = options_.input_size, G = S / 8;
  std::vector<cv::Mat> blobs;
  try {
    // 1 x 3 x S x S with the grey image in each channel.
    const int shape[4] = {1, 3, S, S};
    cv::Mat blob(4, shape, CV_32F);
    const size_t plane = static_cast<size_t>(S) * S;
    for (int c = 0; c < 3; ++c) {
      cv::Mat dst(S, S, CV_32F, blob.ptr<float>() + c * plane);
      input.copyTo(dst);
    }
    net_.setInput(blob);
    net_.forward(blobs, output_names_);
  } catch (const cv::Exception& e) {
    return InternalError(std::string("forward pass failed (input 1x3x") + std::to_string(S) + "x" +
                         std::to_string(S) + "): " + e.what());
  }
  Outputs o;
  std::string found;
  for (size_t i = 0; i < blobs.size(); ++i) {
    const cv::Mat& b = blobs[i];
    found += (found.empty() ? "" : ", ") + (i < output_names_.size() ? output_names_[i] : "?") +
             " " + Shape(b);
    if (b.dims != 4 || b.size[0] != 1 || b.size[2] != G || b.size[3] != G || b.type() != CV_32F)
      continue;
    if (b.size[1] == 64) o.descriptors = b;
    if (b.size[1] == 65) o.logits = b;
    if (b.size[1] == 1) o.reliability = b;
  }
  if (o.descriptors.empty() || o.logits.empty() || o.reliability.empty())
    return InvalidArgumentError("expected three float outputs 1x64x" + std::to_string(G) + "x" +
                                std::to_string(G) +
                                " (descriptors), 1x65x... (keypoint logits) "
                                "and 1x1x... (reliability); the network gave: " +
                                found);
  return o;
}

Result<XfeatFeatures> XfeatExtractor::Extract(const cv::Mat& image, const cv::Mat& mask,
                                              int max_features) {
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_8UC3))
    return InvalidArgumentError("xfeat: the image must be a non-empty CV_8UC1 or CV_8UC3");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image.size()))
    return InvalidArgumentError("xfeat: the mask must be CV_8UC1 of the image size");
  const int cap = max_features > 0 ? std::min(max_features, 100000) : options_.max_features;
  const int S = options_.input_size, G = S / 8;

  auto t0 = std::chrono::steady_clock::now();
  cv::Mat gray;
  if (image.channels() == 3) {
    // The network's own first layer averages the channels; do the same.
    cv::Mat f;
    image.convertTo(f, CV_32F);
    std::vector<cv::Mat> ch;
    cv::split(f, ch);
    cv::Mat avg = (ch[0] + ch[1] + ch[2]) / 3.0;
    avg.convertTo(gray, CV_8U);
  } else {
    gray = image;
  }
  const Letterbox lb = ComputeLetterbox(image.cols, image.rows, S);
  cv::Mat input;
  try {
    input = LetterboxImage(gray, lb,
                           options_.padding == "mean" ? Padding::kConstant : Padding::kReflect);
  } catch (const cv::Exception& e) {
    return InternalError(std::string("xfeat: letterbox: ") + e.what());
  }
  timings_.preprocess_ms = MsSince(t0);

  t0 = std::chrono::steady_clock::now();
  NV_ASSIGN_OR_RETURN(Outputs out, Forward(input));
  timings_.forward_ms = MsSince(t0);

  t0 = std::chrono::steady_clock::now();
  XfeatFeatures result;
  const cv::Mat heat = DecodeHeatmap(out.logits.ptr<float>(), G, G);
  std::vector<Peak> peaks =
      FindPeaks(heat, options_.nms_radius, static_cast<float>(options_.detection_threshold),
                lb.content_width, lb.content_height);
  const float* rel = out.reliability.ptr<float>();
  std::vector<Peak> kept;
  kept.reserve(peaks.size());
  const double border = options_.border_px;
  for (Peak& p : peaks) {
    const cv::Point2d q = lb.ToImage(cv::Point2d(p.x, p.y));
    if (!(q.x >= -0.5 + border && q.y >= -0.5 + border && q.x < image.cols - 0.5 - border &&
          q.y < image.rows - 0.5 - border))
      continue;
    if (!mask.empty()) {
      const int u = std::clamp(static_cast<int>(std::lround(q.x)), 0, image.cols - 1);
      const int v = std::clamp(static_cast<int>(std::lround(q.y)), 0, image.rows - 1);
      if (mask.at<uint8_t>(v, u) == 0) continue;
    }
    if (options_.use_reliability) {
      float r = 0.0f;
      SampleBilinear(rel, 1, G, G, InputToGrid(p.x), InputToGrid(p.y), &r);
      p.score = p.heat * r;
    }
    kept.push_back(p);
  }
  KeepTopK(&kept, cap);

  const float* desc = out.descriptors.ptr<float>();
  result.descriptors.create(static_cast<int>(kept.size()), kDescriptorSize, CV_32F);
  result.keypoints.reserve(kept.size());
  const float size_px = static_cast<float>(8.0 / std::min(lb.scale_x, lb.scale_y));
  int rows = 0;
  for (const Peak& p : kept) {
    float* d = result.descriptors.ptr<float>(rows);
    SampleBilinear(desc, kDescriptorSize, G, G, InputToGrid(p.x), InputToGrid(p.y), d);
    double n2 = 0.0;
    for (int c = 0; c < kDescriptorSize; ++c) n2 += static_cast<double>(d[c]) * d[c];
    if (!(n2 > 1e-24) || !std::isfinite(n2)) continue;  // no direction: not describable
    const float inv = static_cast<float>(1.0 / std::sqrt(n2));
    for (int c = 0; c < kDescriptorSize; ++c) d[c] *= inv;
    const cv::Point2d q = lb.ToImage(cv::Point2d(p.x, p.y));
    result.keypoints.emplace_back(static_cast<float>(q.x), static_cast<float>(q.y), size_px, -1.0f,
                                  p.score, 0);
    ++rows;
  }
  result.descriptors = result.descriptors.rowRange(0, rows).clone();
  timings_.decode_ms = MsSince(t0);
  return result;
}

}  // namespace nerfvins::xfeat
