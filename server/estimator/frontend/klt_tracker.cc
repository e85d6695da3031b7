#include "server/estimator/frontend/klt_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/video/tracking.hpp>
#include <sstream>
#include <utility>

namespace nerfvins {
namespace {

/// Bounds of the client-settable options (see KltTrackerOptions).
constexpr int kMaxFeatures = 10000;
constexpr int kMaxGridCells = 256;
constexpr int kMinCellPx = 8;

template <typename T>
std::string Str(const T& v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

Status FieldError(const std::string& field, const std::string& rule, const std::string& value) {
  return InvalidArgumentError("tracker." + field + " must be " + rule + ", got " + value);
}

/// Uniform grid of buckets of side min_distance for exact min-distance queries.
class DistanceGrid {
 public:
  DistanceGrid(int width, int height, double min_distance)
      : min_distance_(min_distance), min_distance_sq_(min_distance * min_distance) {
    if (min_distance_ <= 0.0) return;
    cols_ = std::max(1, static_cast<int>(std::ceil(width / min_distance_)));
    rows_ = std::max(1, static_cast<int>(std::ceil(height / min_distance_)));
    cells_.resize(static_cast<size_t>(cols_) * rows_);
  }

  void Insert(const cv::Point2f& p) {
    if (min_distance_ <= 0.0) return;
    cells_[Index(CellX(p.x), CellY(p.y))].push_back(p);
  }

  /// True when some inserted point is closer than min_distance to p.
  bool HasNeighbour(const cv::Point2f& p) const {
    if (min_distance_ <= 0.0) return false;
    const int cx = CellX(p.x);
    const int cy = CellY(p.y);
    for (int y = std::max(0, cy - 1); y <= std::min(rows_ - 1, cy + 1); ++y) {
      for (int x = std::max(0, cx - 1); x <= std::min(cols_ - 1, cx + 1); ++x) {
        for (const cv::Point2f& q : cells_[Index(x, y)]) {
          const double dx = q.x - p.x;
          const double dy = q.y - p.y;
          if (dx * dx + dy * dy < min_distance_sq_) return true;
        }
      }
    }
    return false;
  }

 private:
  int CellX(float x) const {
    return std::clamp(static_cast<int>(std::floor(x / min_distance_)), 0, cols_ - 1);
  }
  int CellY(float y) const {
    return std::clamp(static_cast<int>(std::floor(y / min_distance_)), 0, rows_ - 1);
  }
  size_t Index(int x, int y) const { return static_cast<size_t>(y) * cols_ + x; }

  double min_distance_;
  double min_distance_sq_;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<std::vector<cv::Point2f>> cells_;
};

/// Keeps the entries of `v` whose flag is set (stable).
template <typename T>
void Compact(std::vector<T>* v, const std::vector<unsigned char>& keep) {
  size_t out = 0;
  for (size_t i = 0; i < v->size(); ++i) {
    if (keep[i]) (*v)[out++] = std::move((*v)[i]);
  }
  v->resize(out);
}

}  // namespace

Status KltTrackerOptions::Validate() const {
  // Upper bounds keep client-settable values (session overrides) from
  // overflowing the grid arithmetic or asking for unbounded work.
  if (num_features <= 0 || num_features > kMaxFeatures) {
    return FieldError("num_features", "in [1, " + Str(kMaxFeatures) + "]", Str(num_features));
  }
  if (fast_threshold < 1 || fast_threshold > 255) {
    return FieldError("fast_threshold", "in [1, 255]", Str(fast_threshold));
  }
  if (grid_cols < 1 || grid_cols > kMaxGridCells) {
    return FieldError("grid_cols", "in [1, " + Str(kMaxGridCells) + "]", Str(grid_cols));
  }
  if (grid_rows < 1 || grid_rows > kMaxGridCells) {
    return FieldError("grid_rows", "in [1, " + Str(kMaxGridCells) + "]", Str(grid_rows));
  }
  if (!(min_pixel_distance >= 0.0 && min_pixel_distance <= 1000.0)) {
    return FieldError("min_pixel_distance", "in [0, 1000]", Str(min_pixel_distance));
  }
  if (pyramid_levels < 0 || pyramid_levels > 8) {
    return FieldError("pyramid_levels", "in [0, 8]", Str(pyramid_levels));
  }
  if (window_size < 5 || window_size > 63) {
    return FieldError("window_size", "in [5, 63]", Str(window_size));
  }
  if (klt_max_iterations < 1 || klt_max_iterations > 1000) {
    return FieldError("klt_max_iterations", "in [1, 1000]", Str(klt_max_iterations));
  }
  if (!(klt_epsilon_px > 0.0) || !std::isfinite(klt_epsilon_px)) {
    return FieldError("klt_epsilon_px", "finite and > 0", Str(klt_epsilon_px));
  }
  if (!(klt_min_eigen_threshold >= 0.0) || !std::isfinite(klt_min_eigen_threshold)) {
    return FieldError("klt_min_eigen_threshold", "finite and >= 0", Str(klt_min_eigen_threshold));
  }
  if (histogram != "none" && histogram != "equalize" && histogram != "clahe") {
    return FieldError("histogram", "one of none | equalize | clahe", "'" + histogram + "'");
  }
  if (!(clahe_clip_limit > 0.0) || !std::isfinite(clahe_clip_limit)) {
    return FieldError("clahe_clip_limit", "finite and > 0", Str(clahe_clip_limit));
  }
  if (clahe_tiles < 1 || clahe_tiles > 64) {
    return FieldError("clahe_tiles", "in [1, 64]", Str(clahe_tiles));
  }
  if (std::isnan(fb_threshold_px)) return FieldError("fb_threshold_px", "a number", "NaN");
  if (border_px < 0 || border_px > 10000) {
    return FieldError("border_px", "in [0, 10000]", Str(border_px));
  }
  if (!(ransac_threshold_px > 0.0) || !std::isfinite(ransac_threshold_px)) {
    return FieldError("ransac_threshold_px", "finite and > 0", Str(ransac_threshold_px));
  }
  if (!(ransac_confidence > 0.0 && ransac_confidence < 1.0)) {
    return FieldError("ransac_confidence", "in (0, 1)", Str(ransac_confidence));
  }
  if (ransac_max_iterations < 1 || ransac_max_iterations > 100000) {
    return FieldError("ransac_max_iterations", "in [1, 100000]", Str(ransac_max_iterations));
  }
  if (ransac_min_features < 8 || ransac_min_features > kMaxFeatures) {
    return FieldError("ransac_min_features", "in [8, " + Str(kMaxFeatures) + "]",
                      Str(ransac_min_features));
  }
  return Status::Ok();
}

Result<std::unique_ptr<KltTracker>> KltTracker::Create(const Camera& camera,
                                                       const KltTrackerOptions& options,
                                                       std::shared_ptr<FeatureDatabase> database) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (camera.width() <= 0 || camera.height() <= 0) {
    return InvalidArgumentError("KltTracker: camera size must be positive, got " +
                                Str(camera.width()) + "x" + Str(camera.height()));
  }
  if (4 * options.border_px >= std::min(camera.width(), camera.height())) {
    return FieldError(
        "border_px",
        "< min(width, height) / 4 = " + Str(std::min(camera.width(), camera.height()) / 4.0) +
            " for a " + Str(camera.width()) + "x" + Str(camera.height()) + " camera",
        Str(options.border_px));
  }
  // A detection cell must hold a FAST corner with its suppression window.
  if (options.grid_cols > camera.width() / kMinCellPx) {
    return FieldError("grid_cols",
                      "<= width / " + Str(kMinCellPx) + " = " + Str(camera.width() / kMinCellPx) +
                          " for a " + Str(camera.width()) + " px wide camera",
                      Str(options.grid_cols));
  }
  if (options.grid_rows > camera.height() / kMinCellPx) {
    return FieldError("grid_rows",
                      "<= height / " + Str(kMinCellPx) + " = " + Str(camera.height() / kMinCellPx) +
                          " for a " + Str(camera.height()) + " px high camera",
                      Str(options.grid_rows));
  }
  Histogram histogram = Histogram::kNone;
  if (options.histogram == "equalize") histogram = Histogram::kEqualize;
  if (options.histogram == "clahe") histogram = Histogram::kClahe;
  if (!database) database = std::make_shared<FeatureDatabase>();
  try {
    return std::unique_ptr<KltTracker>(
        new KltTracker(camera, options, histogram, std::move(database)));
  } catch (const std::exception& e) {
    return InternalError(std::string("KltTracker::Create: ") + e.what());
  }
}

KltTracker::KltTracker(const Camera& camera, const KltTrackerOptions& options, Histogram histogram,
                       std::shared_ptr<FeatureDatabase> database)
    : camera_(camera), options_(options), histogram_(histogram), database_(std::move(database)) {
  if (histogram_ == Histogram::kClahe) {
    clahe_ = cv::createCLAHE(options_.clahe_clip_limit,
                             cv::Size(options_.clahe_tiles, options_.clahe_tiles));
  }
}

std::optional<int64_t> KltTracker::last_t_ns() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_t_ns_;
}

void KltTracker::SetPredictedRotation(const Mat3& R_curr_prev) {
  std::lock_guard<std::mutex> lock(mu_);
  if (R_curr_prev.allFinite()) {
    R_curr_prev_ = R_curr_prev;
  } else {
    R_curr_prev_.reset();
  }
}

void KltTracker::Reset() {
  std::lock_guard<std::mutex> lock(mu_);
  ids_.clear();
  uv_.clear();
  xy_.clear();
  prev_pyr_.clear();
  R_curr_prev_.reset();
}

std::vector<ActiveFeature> KltTracker::ActiveFeatures() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<ActiveFeature> out(ids_.size());
  for (size_t i = 0; i < ids_.size(); ++i) {
    out[i].id = ids_[i];
    out[i].uv = Vec2(uv_[i].x, uv_[i].y);
  }
  return out;
}

bool KltTracker::Undistort(const cv::Point2f& uv, Vec2* xy) const {
  return camera_.UndistortToNormalized(Vec2(uv.x, uv.y), xy) && xy->allFinite();
}

Result<FeatureId> KltTracker::AddFeature(const Vec2& uv) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!last_t_ns_) {
    return FailedPreconditionError("KltTracker::AddFeature: no image has been tracked yet");
  }
  if (!uv.allFinite() || !camera_.InImage(uv, options_.border_px)) {
    return InvalidArgumentError("KltTracker::AddFeature: pixel (" + Str(uv.x()) + ", " +
                                Str(uv.y()) + ") is not inside the " + Str(camera_.width()) + "x" +
                                Str(camera_.height()) + " image with a border of " +
                                Str(options_.border_px) + " px (tracker.border_px)");
  }
  const cv::Point2f p(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
  Vec2 xy;
  if (!Undistort(p, &xy)) {
    return InvalidArgumentError("KltTracker::AddFeature: pixel (" + Str(uv.x()) + ", " +
                                Str(uv.y()) + ") cannot be undistorted");
  }
  const FeatureId id = next_id_++;
  ids_.push_back(id);
  uv_.push_back(p);
  xy_.push_back(xy);
  database_->AddObservation(id, FeatureObservation{*last_t_ns_, Vec2(p.x, p.y), xy});
  return id;
}

Status KltTracker::CheckImage(int64_t t_ns, const cv::Mat& image) const {
  const std::string where = "KltTracker::Track(t_ns=" + Str(t_ns) + "): ";
  if (image.empty()) return InvalidArgumentError(where + "image is empty");
  if (image.type() != CV_8UC1 && image.type() != CV_8UC3) {
    return InvalidArgumentError(where + "image type is " + cv::typeToString(image.type()) +
                                "; expected CV_8UC1 (grey) or CV_8UC3 (R,G,B)");
  }
  if (image.cols != camera_.width() || image.rows != camera_.height()) {
    return InvalidArgumentError(where + "image is " + Str(image.cols) + "x" + Str(image.rows) +
                                " but the camera is " + Str(camera_.width()) + "x" +
                                Str(camera_.height()));
  }
  if (last_t_ns_ && t_ns <= *last_t_ns_) {
    return InvalidArgumentError(where + "timestamps must strictly increase, got t_ns=" + Str(t_ns) +
                                " after t_ns=" + Str(*last_t_ns_));
  }
  return Status::Ok();
}

cv::Mat KltTracker::Normalize(const cv::Mat& image) {
  cv::Mat grey = image;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey_buffer_, cv::COLOR_RGB2GRAY);
    grey = grey_buffer_;
  }
  switch (histogram_) {
    case Histogram::kNone:
      return grey;
    case Histogram::kEqualize:
      cv::equalizeHist(grey, normalized_buffer_);
      return normalized_buffer_;
    case Histogram::kClahe:
      clahe_->apply(grey, normalized_buffer_);
      return normalized_buffer_;
  }
  return grey;
}

Result<TrackerStats> KltTracker::Track(int64_t t_ns, const cv::Mat& image) {
  const auto start = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  if (Status bad = CheckImage(t_ns, image); !bad.ok()) {
    R_curr_prev_.reset();  // the motion hint was for this image
    return bad;
  }
  TrackerStats stats;
  try {
    const cv::Mat grey = Normalize(image);
    const cv::Size window(options_.window_size, options_.window_size);
    cv::buildOpticalFlowPyramid(grey, curr_pyr_, window, options_.pyramid_levels,
                                /*withDerivatives=*/true);
    if (!prev_pyr_.empty() && !ids_.empty()) {
      TrackExisting(&stats);
    } else {
      stats.num_rejected_klt = static_cast<int>(ids_.size());
      ids_.clear();
      uv_.clear();
      xy_.clear();
    }
    stats.num_tracked = static_cast<int>(ids_.size());
    DetectNew(grey, &stats);
  } catch (const std::exception& e) {  // cv::Exception, std::bad_alloc
    // Leave a consistent state: the next image starts from scratch.
    ids_.clear();
    uv_.clear();
    xy_.clear();
    prev_pyr_.clear();
    return InternalError("KltTracker::Track(t_ns=" + Str(t_ns) + "): " + e.what());
  }
  R_curr_prev_.reset();
  std::swap(prev_pyr_, curr_pyr_);
  last_t_ns_ = t_ns;

  std::vector<std::pair<FeatureId, FeatureObservation>> batch(ids_.size());
  for (size_t i = 0; i < ids_.size(); ++i) {
    batch[i] = {ids_[i], FeatureObservation{t_ns, Vec2(uv_[i].x, uv_[i].y), xy_[i]}};
  }
  database_->AddObservations(batch);

  stats.num_active = static_cast<int>(ids_.size());
  stats.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

void KltTracker::TrackExisting(TrackerStats* stats) {
  const size_t n = ids_.size();
  const cv::Size window(options_.window_size, options_.window_size);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                  options_.klt_max_iterations, options_.klt_epsilon_px);

  // Initial guess: rotation-only prediction when given, else the old pixel.
  pred_uv_ = uv_;
  if (R_curr_prev_) {
    for (size_t i = 0; i < n; ++i) {
      const Vec3 b = *R_curr_prev_ * Vec3(xy_[i].x(), xy_[i].y(), 1.0);
      if (b.z() <= 1e-3) continue;
      const Vec2 uv = camera_.DistortNormalized(b.head<2>() / b.z());
      if (uv.allFinite() && camera_.InImage(uv)) {
        pred_uv_[i] = cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
      }
    }
  }
  next_uv_ = pred_uv_;
  const int flags = R_curr_prev_ ? cv::OPTFLOW_USE_INITIAL_FLOW : 0;
  cv::calcOpticalFlowPyrLK(prev_pyr_, curr_pyr_, uv_, next_uv_, status_, err_, window,
                           options_.pyramid_levels, criteria, flags,
                           options_.klt_min_eigen_threshold);

  for (size_t i = 0; i < n; ++i) {
    status_[i] =
        status_[i] && camera_.InImage(Vec2(next_uv_[i].x, next_uv_[i].y), options_.border_px);
  }
  Compact(&ids_, status_);
  Compact(&uv_, status_);
  Compact(&xy_, status_);
  Compact(&next_uv_, status_);
  Compact(&pred_uv_, status_);

  // Forward-backward check: track the survivors back into the previous image.
  // The backward pass starts from the new pixel moved back by the predicted
  // displacement (zero without a prediction), never from the answer itself.
  if (options_.fb_threshold_px > 0.0 && !ids_.empty()) {
    back_uv_.resize(ids_.size());
    for (size_t i = 0; i < ids_.size(); ++i) back_uv_[i] = next_uv_[i] - (pred_uv_[i] - uv_[i]);
    std::vector<unsigned char> back_status;
    cv::calcOpticalFlowPyrLK(curr_pyr_, prev_pyr_, next_uv_, back_uv_, back_status, err_, window,
                             options_.pyramid_levels, criteria, cv::OPTFLOW_USE_INITIAL_FLOW,
                             options_.klt_min_eigen_threshold);
    const double thr_sq = options_.fb_threshold_px * options_.fb_threshold_px;
    for (size_t i = 0; i < ids_.size(); ++i) {
      const double dx = back_uv_[i].x - uv_[i].x;
      const double dy = back_uv_[i].y - uv_[i].y;
      back_status[i] = back_status[i] && dx * dx + dy * dy <= thr_sq;
    }
    Compact(&ids_, back_status);
    Compact(&uv_, back_status);
    Compact(&xy_, back_status);
    Compact(&next_uv_, back_status);
  }

  // Undistort the new pixels.
  std::vector<Vec2> next_xy(ids_.size());
  std::vector<unsigned char> ok(ids_.size());
  for (size_t i = 0; i < ids_.size(); ++i) ok[i] = Undistort(next_uv_[i], &next_xy[i]);
  Compact(&ids_, ok);
  Compact(&uv_, ok);
  Compact(&xy_, ok);
  Compact(&next_uv_, ok);
  Compact(&next_xy, ok);
  stats->num_rejected_klt = static_cast<int>(n - ids_.size());

  // Fundamental-matrix RANSAC on ideal (undistorted) pixels.
  const size_t m = ids_.size();
  if (static_cast<int>(m) >= options_.ransac_min_features) {
    std::vector<cv::Point2f> p0(m);
    std::vector<cv::Point2f> p1(m);
    const double fx = camera_.fx();
    const double fy = camera_.fy();
    const double cx = camera_.cx();
    const double cy = camera_.cy();
    for (size_t i = 0; i < m; ++i) {
      p0[i] = cv::Point2f(static_cast<float>(fx * xy_[i].x() + cx),
                          static_cast<float>(fy * xy_[i].y() + cy));
      p1[i] = cv::Point2f(static_cast<float>(fx * next_xy[i].x() + cx),
                          static_cast<float>(fy * next_xy[i].y() + cy));
    }
    std::vector<unsigned char> inlier;
    const cv::Mat F =
        cv::findFundamentalMat(p0, p1, cv::FM_RANSAC, options_.ransac_threshold_px,
                               options_.ransac_confidence, options_.ransac_max_iterations, inlier);
    // No model (degenerate input): keep everything rather than drop all.
    if (!F.empty() && inlier.size() == m) {
      Compact(&ids_, inlier);
      Compact(&next_uv_, inlier);
      Compact(&next_xy, inlier);
      stats->num_rejected_ransac = static_cast<int>(m - ids_.size());
    }
  }
  uv_ = std::move(next_uv_);
  xy_ = std::move(next_xy);
  next_uv_.clear();
}

void KltTracker::DetectNew(const cv::Mat& grey, TrackerStats* stats) {
  const int target = options_.num_features;
  if (static_cast<int>(ids_.size()) >= target) return;
  const int w = camera_.width();
  const int h = camera_.height();
  const int cols = options_.grid_cols;
  const int rows = options_.grid_rows;
  const int num_cells = cols * rows;
  const int quota = (target + num_cells - 1) / num_cells;
  const double cell_w = static_cast<double>(w) / cols;
  const double cell_h = static_cast<double>(h) / rows;
  auto cell_of = [&](const cv::Point2f& p) {
    const int cx = std::clamp(static_cast<int>(p.x / cell_w), 0, cols - 1);
    const int cy = std::clamp(static_cast<int>(p.y / cell_h), 0, rows - 1);
    return cy * cols + cx;
  };

  DistanceGrid occupied(w, h, options_.min_pixel_distance);
  std::vector<int> count(num_cells, 0);
  for (const cv::Point2f& p : uv_) {
    occupied.Insert(p);
    ++count[cell_of(p)];
  }

  // FAST-9 with non-maximum suppression on `roi`, grown by the 3 px radius of
  // the FAST circle + 1 px for the suppression neighbourhood, so the corners
  // found inside `roi` are exactly those of a whole-image detection. Appends
  // the corners inside `roi` and inside the border.
  std::vector<cv::KeyPoint> found;
  auto detect = [&](const cv::Rect& roi) {
    const cv::Rect grown =
        cv::Rect(roi.x - 4, roi.y - 4, roi.width + 8, roi.height + 8) & cv::Rect(0, 0, w, h);
    found.clear();
    cv::FAST(grey(grown), found, options_.fast_threshold, /*nonmaxSuppression=*/true,
             cv::FastFeatureDetector::TYPE_9_16);
    for (cv::KeyPoint& k : found) {
      k.pt.x += static_cast<float>(grown.x);
      k.pt.y += static_cast<float>(grown.y);
      if (!roi.contains(cv::Point(static_cast<int>(k.pt.x), static_cast<int>(k.pt.y)))) continue;
      if (!camera_.InImage(Vec2(k.pt.x, k.pt.y), options_.border_px)) continue;
      keypoints_.push_back(k);
    }
  };
  // Strongest first; ties by row, then column (deterministic).
  auto sort_keypoints = [&] {
    std::sort(keypoints_.begin(), keypoints_.end(),
              [](const cv::KeyPoint& a, const cv::KeyPoint& c) {
                if (a.response != c.response) return a.response > c.response;
                if (a.pt.y != c.pt.y) return a.pt.y < c.pt.y;
                return a.pt.x < c.pt.x;
              });
  };
  auto cell_rect = [&](int c) {
    const int cx = c % cols;
    const int cy = c / cols;
    const int x0 = static_cast<int>(std::ceil(cx * cell_w));
    const int y0 = static_cast<int>(std::ceil(cy * cell_h));
    const int x1 = cx == cols - 1 ? w : static_cast<int>(std::ceil((cx + 1) * cell_w));
    const int y1 = cy == rows - 1 ? h : static_cast<int>(std::ceil((cy + 1) * cell_h));
    return cv::Rect(x0, y0, x1 - x0, y1 - y0);
  };

  int total = static_cast<int>(ids_.size());
  std::vector<cv::Point2f> accepted;
  accepted.reserve(target - total);
  auto try_accept = [&](const cv::Point2f& p, int cell) {
    if (occupied.HasNeighbour(p)) return false;
    occupied.Insert(p);
    ++count[cell];
    ++total;
    accepted.push_back(p);
    return true;
  };

  // Pass 1: only the cells below their quota are searched, each up to it.
  keypoints_.clear();
  for (int c = 0; c < num_cells; ++c) {
    if (count[c] < quota) detect(cell_rect(c));
  }
  sort_keypoints();
  std::vector<unsigned char> taken(keypoints_.size(), 0);
  for (size_t i = 0; i < keypoints_.size() && total < target; ++i) {
    const int cell = cell_of(keypoints_[i].pt);
    if (count[cell] >= quota) continue;
    taken[i] = try_accept(keypoints_[i].pt, cell);
  }

  // Pass 2 (texture-poor cells left the target unmet): the whole image, no
  // quota, strongest first.
  if (total < target) {
    std::vector<cv::Point2f> taken_pts;
    for (size_t i = 0; i < keypoints_.size(); ++i) {
      if (taken[i]) taken_pts.push_back(keypoints_[i].pt);
    }
    keypoints_.clear();
    detect(cv::Rect(0, 0, w, h));
    sort_keypoints();
    for (size_t i = 0; i < keypoints_.size() && total < target; ++i) {
      const cv::Point2f& p = keypoints_[i].pt;
      if (std::find(taken_pts.begin(), taken_pts.end(), p) != taken_pts.end()) continue;
      try_accept(p, cell_of(p));
    }
  }

  // New ids in acceptance order (pass 1 strongest first, then pass 2).
  for (const cv::Point2f& p : accepted) {
    Vec2 xy;
    if (!Undistort(p, &xy)) continue;
    ids_.push_back(next_id_++);
    uv_.push_back(p);
    xy_.push_back(xy);
    ++stats->num_new;
  }
}

}  // namespace nerfvins
