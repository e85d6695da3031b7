#include "server/estimator/map/matcher.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <sstream>

namespace nerfvins {

namespace {

constexpr int kBlockRows = 64;  // query rows per work item
constexpr float kInf = std::numeric_limits<float>::infinity();

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

/// Best and second-best train distance of one query row (distances in the
/// kernel's units: bits for Hamming, squared L2 for float).
struct RowBest {
  int best = -1;
  float d1 = kInf;
  float d2 = kInf;
};

/// Nearest query of one train column.
struct ColBest {
  float d = kInf;
  int query = -1;
};

inline void UpdateRow(RowBest& r, float d, int t) {
  if (d < r.d1) {
    r.d2 = r.d1;
    r.d1 = d;
    r.best = t;
  } else if (d < r.d2) {
    r.d2 = d;
  }
}

/// Runs body(block) for every block of query rows, in parallel when asked.
template <typename Body>
void ForEachBlock(int num_blocks, int threads, const Body& body) {
  if (num_blocks <= 0) return;
  if (threads == 1 || num_blocks == 1) {
    for (int b = 0; b < num_blocks; ++b) body(b);
    return;
  }
  const double stripes = threads > 0 ? std::min(threads, num_blocks) : -1.0;
  cv::parallel_for_(
      cv::Range(0, num_blocks),
      [&](const cv::Range& range) {
        for (int b = range.start; b < range.end; ++b) body(b);
      },
      stripes);
}

// ---- Hamming ----------------------------------------------------------------

/// Rows of bytes repacked into zero-padded 64-bit words.
struct PackedBits {
  int rows = 0;
  int words = 0;
  std::vector<uint64_t> data;
  const uint64_t* row(int i) const { return data.data() + static_cast<size_t>(i) * words; }
};

PackedBits Pack(const cv::Mat& m) {
  PackedBits p;
  p.rows = m.rows;
  p.words = (m.cols + 7) / 8;
  p.data.assign(static_cast<size_t>(p.rows) * p.words, 0);
  for (int i = 0; i < m.rows; ++i)
    std::memcpy(p.data.data() + static_cast<size_t>(i) * p.words, m.ptr<uint8_t>(i), m.cols);
  return p;
}

template <int kWords>
inline int HammingFixed(const uint64_t* a, const uint64_t* b) {
  int d = 0;
  for (int w = 0; w < kWords; ++w) d += __builtin_popcountll(a[w] ^ b[w]);
  return d;
}

inline int HammingAny(const uint64_t* a, const uint64_t* b, int words) {
  int d = 0;
  for (int w = 0; w < words; ++w) d += __builtin_popcountll(a[w] ^ b[w]);
  return d;
}

template <int kWords>
void HammingBlock(const PackedBits& q, const PackedBits& t, int r0, int r1, RowBest* rows,
                  ColBest* cols) {
  const int nt = t.rows;
  for (int i = r0; i < r1; ++i) {
    const uint64_t* a = q.row(i);
    RowBest r;
    const uint64_t* b = t.row(0);
    for (int j = 0; j < nt; ++j, b += t.words) {
      const int di = kWords > 0 ? HammingFixed<kWords>(a, b) : HammingAny(a, b, t.words);
      const float d = static_cast<float>(di);
      UpdateRow(r, d, j);
      if (cols != nullptr && d < cols[j].d) cols[j] = {d, i};
    }
    rows[i - r0] = r;
  }
}

void HammingDistances(const cv::Mat& query, const cv::Mat& train, int threads, bool need_cols,
                      std::vector<RowBest>* rows, std::vector<ColBest>* cols) {
  const PackedBits q = Pack(query);
  const PackedBits t = Pack(train);
  const int nq = q.rows, nt = t.rows;
  const int num_blocks = (nq + kBlockRows - 1) / kBlockRows;
  rows->assign(nq, RowBest{});
  std::vector<ColBest> block_cols(need_cols ? static_cast<size_t>(num_blocks) * nt : 0);
  ForEachBlock(num_blocks, threads, [&](int b) {
    const int r0 = b * kBlockRows, r1 = std::min(nq, r0 + kBlockRows);
    ColBest* c = need_cols ? block_cols.data() + static_cast<size_t>(b) * nt : nullptr;
    RowBest* r = rows->data() + r0;
    switch (q.words) {
      case 1:
        HammingBlock<1>(q, t, r0, r1, r, c);
        break;
      case 2:
        HammingBlock<2>(q, t, r0, r1, r, c);
        break;
      case 4:
        HammingBlock<4>(q, t, r0, r1, r, c);
        break;  // ORB, BRIEF-32
      case 8:
        HammingBlock<8>(q, t, r0, r1, r, c);
        break;  // AKAZE (61 B), BRISK (64 B)
      default:
        HammingBlock<0>(q, t, r0, r1, r, c);
        break;
    }
  });
  if (!need_cols) return;
  // Merge per-block column minima in block (= query) order: ties keep the
  // lowest query index, independent of the thread schedule.
  cols->assign(nt, ColBest{});
  for (int b = 0; b < num_blocks; ++b) {
    const ColBest* c = block_cols.data() + static_cast<size_t>(b) * nt;
    for (int j = 0; j < nt; ++j)
      if (c[j].d < (*cols)[j].d) (*cols)[j] = c[j];
  }
}

// ---- L2 -----------------------------------------------------------------------

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Squared L2 distances (clamped at 0) by |q|^2 + |t|^2 - 2 q.t.
void L2Distances(const cv::Mat& query_in, const cv::Mat& train_in, int threads, bool need_cols,
                 std::vector<RowBest>* rows, std::vector<ColBest>* cols) {
  const cv::Mat query = query_in.isContinuous() ? query_in : query_in.clone();
  const cv::Mat train = train_in.isContinuous() ? train_in : train_in.clone();
  const int nq = query.rows, nt = train.rows, dim = query.cols;
  Eigen::Map<const RowMajorF> Q(query.ptr<float>(), nq, dim);
  Eigen::Map<const RowMajorF> T(train.ptr<float>(), nt, dim);
  const Eigen::VectorXf q_norm2 = Q.rowwise().squaredNorm();
  const Eigen::RowVectorXf t_norm2 = T.rowwise().squaredNorm().transpose();
  const int num_blocks = (nq + kBlockRows - 1) / kBlockRows;
  rows->assign(nq, RowBest{});
  std::vector<ColBest> block_cols(need_cols ? static_cast<size_t>(num_blocks) * nt : 0);
  ForEachBlock(num_blocks, threads, [&](int b) {
    const int r0 = b * kBlockRows, r1 = std::min(nq, r0 + kBlockRows);
    const int n = r1 - r0;
    RowMajorF G(n, nt);
    G.noalias() = Q.middleRows(r0, n) * T.transpose();
    ColBest* c = need_cols ? block_cols.data() + static_cast<size_t>(b) * nt : nullptr;
    for (int i = 0; i < n; ++i) {
      const float qn = q_norm2[r0 + i];
      const float* g = G.data() + static_cast<size_t>(i) * nt;
      RowBest r;
      for (int j = 0; j < nt; ++j) {
        const float d = std::max(0.0f, qn + t_norm2[j] - 2.0f * g[j]);
        UpdateRow(r, d, j);
        if (c != nullptr && d < c[j].d) c[j] = {d, r0 + i};
      }
      (*rows)[r0 + i] = r;
    }
  });
  if (!need_cols) return;
  cols->assign(nt, ColBest{});
  for (int b = 0; b < num_blocks; ++b) {
    const ColBest* c = block_cols.data() + static_cast<size_t>(b) * nt;
    for (int j = 0; j < nt; ++j)
      if (c[j].d < (*cols)[j].d) (*cols)[j] = c[j];
  }
}

Status CheckDescriptorMatrix(const cv::Mat& m, const char* what, int norm_type) {
  if (m.empty()) return Status::Ok();
  if (m.dims != 2 || m.channels() != 1)
    return InvalidArgumentError(std::string("MatchDescriptors: ") + what +
                                " descriptors must be a single-channel 2-D matrix");
  if (norm_type == cv::NORM_HAMMING && m.depth() != CV_8U)
    return InvalidArgumentError(std::string("MatchDescriptors: ") + what +
                                " descriptors must be CV_8U for NORM_HAMMING, got type " +
                                std::to_string(m.type()));
  if (norm_type == cv::NORM_L2 && m.depth() != CV_32F)
    return InvalidArgumentError(std::string("MatchDescriptors: ") + what +
                                " descriptors must be CV_32F for NORM_L2, got type " +
                                std::to_string(m.type()));
  return Status::Ok();
}

// ---- Geometry -------------------------------------------------------------------

Mat3 Intrinsics(const Camera& c) {
  Mat3 K = Mat3::Identity();
  K(0, 0) = c.fx();
  K(1, 1) = c.fy();
  K(0, 2) = c.cx();
  K(1, 2) = c.cy();
  return K;
}

/// Undistorted pixel of a distorted one (false if undistortion fails).
bool UndistortedPixel(const Camera& c, const Vec2& uv, Vec2* u, Vec2* xy) {
  if (!uv.allFinite() || !c.UndistortToNormalized(uv, xy)) return false;
  *u = Vec2(c.fx() * xy->x() + c.cx(), c.fy() * xy->y() + c.cy());
  return true;
}

/// Projection of a direction d (camera frame) through the ideal pinhole of c.
bool PinholePixel(const Camera& c, const Vec3& d, Vec2* u) {
  if (!(d.z() > 1e-12)) return false;
  *u = Vec2(c.fx() * d.x() / d.z() + c.cx(), c.fy() * d.y() / d.z() + c.cy());
  return true;
}

Status CheckCameraValid(const Camera& c, const char* what) {
  if (c.width() <= 0 || c.height() <= 0 || !(c.fx() > 0) || !(c.fy() > 0))
    return InvalidArgumentError(std::string(what) + " is not a valid camera (" + c.ToString() +
                                ")");
  return Status::Ok();
}

Status KeypointsToPixels(const std::vector<cv::KeyPoint>& kq, const std::vector<cv::KeyPoint>& kt,
                         const std::vector<DescriptorMatch>& matches, std::vector<Vec2>* uq,
                         std::vector<Vec2>* ut) {
  uq->clear();
  ut->clear();
  uq->reserve(matches.size());
  ut->reserve(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    const DescriptorMatch& m = matches[i];
    if (m.query < 0 || m.query >= static_cast<int>(kq.size()) || m.train < 0 ||
        m.train >= static_cast<int>(kt.size()))
      return InvalidArgumentError(
          "matches[" + std::to_string(i) + "] = (" + std::to_string(m.query) + ", " +
          std::to_string(m.train) + ") indexes outside the keypoint sets (" +
          std::to_string(kq.size()) + " query, " + std::to_string(kt.size()) + " train)");
    uq->emplace_back(kq[m.query].pt.x, kq[m.query].pt.y);
    ut->emplace_back(kt[m.train].pt.x, kt[m.train].pt.y);
  }
  return Status::Ok();
}

}  // namespace

// ---------------------------------------------------------------------------
// Options
// ---------------------------------------------------------------------------

Status MatcherOptions::Validate(const std::string& key_path) const {
  if (!(ratio > 0.0 && ratio <= 1.0))
    return InvalidArgumentError(key_path + ".ratio must be in (0, 1], got " + Num(ratio));
  if (!(max_distance >= 0.0) || !std::isfinite(max_distance))
    return InvalidArgumentError(
        key_path + ".max_distance must be finite and >= 0 (0 = no cap), got " + Num(max_distance));
  if (threads < 0 || threads > 256)
    return InvalidArgumentError(key_path +
                                ".threads must be in [0, 256] (0 = OpenCV's count), got " +
                                std::to_string(threads));
  return Status::Ok();
}

Status EpipolarCheckOptions::Validate(const std::string& key_path) const {
  if (!(max_error_px > 0.0 && max_error_px <= 1000.0))
    return InvalidArgumentError(key_path + ".max_error_px must be in (0, 1000], got " +
                                Num(max_error_px));
  if (!(min_baseline >= 0.0) || !std::isfinite(min_baseline))
    return InvalidArgumentError(key_path + ".min_baseline must be finite and >= 0, got " +
                                Num(min_baseline));
  return Status::Ok();
}

Status FundamentalRansacOptions::Validate(const std::string& key_path) const {
  if (!(threshold_px > 0.0 && threshold_px <= 1000.0))
    return InvalidArgumentError(key_path + ".threshold_px must be in (0, 1000], got " +
                                Num(threshold_px));
  if (!(confidence > 0.0 && confidence < 1.0))
    return InvalidArgumentError(key_path + ".confidence must be in (0, 1), got " + Num(confidence));
  if (max_iterations < 1 || max_iterations > 1000000)
    return InvalidArgumentError(key_path + ".max_iterations must be in [1, 1000000], got " +
                                std::to_string(max_iterations));
  if (min_matches < 8)
    return InvalidArgumentError(key_path + ".min_matches must be >= 8, got " +
                                std::to_string(min_matches));
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Matching
// ---------------------------------------------------------------------------

Result<std::vector<DescriptorMatch>> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                                      int norm_type, const MatcherOptions& options,
                                                      MatchStats* stats) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (norm_type != cv::NORM_HAMMING && norm_type != cv::NORM_L2)
    return InvalidArgumentError("MatchDescriptors: norm_type must be cv::NORM_HAMMING (" +
                                std::to_string(cv::NORM_HAMMING) + ") or cv::NORM_L2 (" +
                                std::to_string(cv::NORM_L2) + "), got " +
                                std::to_string(norm_type));
  NV_RETURN_IF_ERROR(CheckDescriptorMatrix(query, "query", norm_type));
  NV_RETURN_IF_ERROR(CheckDescriptorMatrix(train, "train", norm_type));
  MatchStats s;
  s.num_query = query.empty() ? 0 : query.rows;
  s.num_train = train.empty() ? 0 : train.rows;
  std::vector<DescriptorMatch> out;
  if (s.num_query == 0 || s.num_train == 0) {
    if (stats) *stats = s;
    return out;
  }
  if (query.cols != train.cols)
    return InvalidArgumentError("MatchDescriptors: query descriptors have " +
                                std::to_string(query.cols) + " columns, train descriptors " +
                                std::to_string(train.cols));
  if (query.cols == 0) return InvalidArgumentError("MatchDescriptors: descriptors have 0 columns");

  std::vector<RowBest> rows;
  std::vector<ColBest> cols;
  const bool l2 = norm_type == cv::NORM_L2;
  try {
    if (l2)
      L2Distances(query, train, options.threads, options.mutual_check, &rows, &cols);
    else
      HammingDistances(query, train, options.threads, options.mutual_check, &rows, &cols);
  } catch (const std::exception& e) {
    return InternalError(std::string("MatchDescriptors: ") + e.what());
  }

  // The kernels return squared distances for L2: compare squares.
  const float ratio = static_cast<float>(l2 ? options.ratio * options.ratio : options.ratio);
  const bool cap = options.max_distance > 0.0;
  const float max_d =
      static_cast<float>(l2 ? options.max_distance * options.max_distance : options.max_distance);
  out.reserve(rows.size());
  for (int i = 0; i < s.num_query; ++i) {
    const RowBest& r = rows[i];
    if (r.best < 0) continue;
    const bool has_second = std::isfinite(r.d2);
    if (has_second && !(r.d1 < ratio * r.d2)) {
      ++s.rejected_ratio;
      continue;
    }
    if (cap && r.d1 > max_d) {
      ++s.rejected_distance;
      continue;
    }
    if (options.mutual_check && cols[r.best].query != i) {
      ++s.rejected_mutual;
      continue;
    }
    DescriptorMatch m;
    m.query = i;
    m.train = r.best;
    m.distance = l2 ? std::sqrt(r.d1) : r.d1;
    m.second_distance = has_second ? (l2 ? std::sqrt(r.d2) : r.d2) : kInf;
    out.push_back(m);
  }
  s.matches = static_cast<int>(out.size());
  if (stats) *stats = s;
  return out;
}

Result<std::vector<DescriptorMatch>> MatchFeatures(const FeatureSet& query, const FeatureSet& train,
                                                   const MatcherOptions& options,
                                                   MatchStats* stats) {
  if (!query.descriptors.empty() && !train.descriptors.empty() &&
      query.norm_type != train.norm_type)
    return InvalidArgumentError("MatchFeatures: the query features use norm " +
                                std::to_string(query.norm_type) + ", the train features norm " +
                                std::to_string(train.norm_type));
  if (!query.descriptors.empty() &&
      query.descriptors.rows != static_cast<int>(query.keypoints.size()))
    return InvalidArgumentError("MatchFeatures: query has " +
                                std::to_string(query.keypoints.size()) + " keypoints but " +
                                std::to_string(query.descriptors.rows) + " descriptors");
  if (!train.descriptors.empty() &&
      train.descriptors.rows != static_cast<int>(train.keypoints.size()))
    return InvalidArgumentError("MatchFeatures: train has " +
                                std::to_string(train.keypoints.size()) + " keypoints but " +
                                std::to_string(train.descriptors.rows) + " descriptors");
  const int norm = query.descriptors.empty() ? train.norm_type : query.norm_type;
  if (query.descriptors.empty() || train.descriptors.empty()) {
    if (stats) {
      *stats = MatchStats{};
      stats->num_query = query.descriptors.rows;
      stats->num_train = train.descriptors.rows;
    }
    return std::vector<DescriptorMatch>{};
  }
  return MatchDescriptors(query.descriptors, train.descriptors, norm, options, stats);
}

// ---------------------------------------------------------------------------
// Geometric verification
// ---------------------------------------------------------------------------

double SymmetricEpipolarErrorPx(const Mat3& F, const Vec2& u_query, const Vec2& u_train) {
  const Vec3 hq(u_query.x(), u_query.y(), 1.0);
  const Vec3 ht(u_train.x(), u_train.y(), 1.0);
  const Vec3 l_query = F * ht;              // epipolar line of u_train in the query image
  const Vec3 l_train = F.transpose() * hq;  // epipolar line of u_query in the train image
  const double algebraic = std::abs(hq.dot(l_query));
  const double nq = std::hypot(l_query.x(), l_query.y());
  const double nt = std::hypot(l_train.x(), l_train.y());
  if (!(nq > 0.0) || !(nt > 0.0) || !std::isfinite(algebraic))
    return std::numeric_limits<double>::infinity();
  return std::max(algebraic / nq, algebraic / nt);
}

Result<GeometricCheckResult> CheckEpipolarKnownPose(const std::vector<Vec2>& uv_query,
                                                    const Camera& camera_query,
                                                    const std::vector<Vec2>& uv_train,
                                                    const Camera& camera_train,
                                                    const SE3d& T_query_train,
                                                    const EpipolarCheckOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (uv_query.size() != uv_train.size())
    return InvalidArgumentError("CheckEpipolarKnownPose: " + std::to_string(uv_query.size()) +
                                " query points but " + std::to_string(uv_train.size()) +
                                " train points");
  NV_RETURN_IF_ERROR(CheckCameraValid(camera_query, "CheckEpipolarKnownPose: camera_query"));
  NV_RETURN_IF_ERROR(CheckCameraValid(camera_train, "CheckEpipolarKnownPose: camera_train"));
  const Mat3 R = T_query_train.R();
  const Vec3 t = T_query_train.p();
  if (!R.allFinite() || !t.allFinite())
    return InvalidArgumentError("CheckEpipolarKnownPose: T_query_train is not finite");

  GeometricCheckResult res;
  res.pure_rotation = t.norm() < options.min_baseline;
  if (!res.pure_rotation) {
    const Mat3 E = Skew(t) * R;
    res.F_query_train =
        Intrinsics(camera_query).inverse().transpose() * E * Intrinsics(camera_train).inverse();
  }
  const size_t n = uv_query.size();
  res.inliers.assign(n, 0);
  res.errors_px.assign(n, std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < n; ++i) {
    Vec2 uq, ut, xq, xt;
    if (!UndistortedPixel(camera_query, uv_query[i], &uq, &xq) ||
        !UndistortedPixel(camera_train, uv_train[i], &ut, &xt))
      continue;
    double e;
    if (!res.pure_rotation) {
      e = SymmetricEpipolarErrorPx(res.F_query_train, uq, ut);
    } else {
      // Infinite homography: x_q ~ R x_t.
      Vec2 uq_pred, ut_pred;
      if (!PinholePixel(camera_query, R * xt.homogeneous(), &uq_pred) ||
          !PinholePixel(camera_train, R.transpose() * xq.homogeneous(), &ut_pred))
        continue;
      e = std::max((uq_pred - uq).norm(), (ut_pred - ut).norm());
    }
    res.errors_px[i] = e;
    if (e <= options.max_error_px) {
      res.inliers[i] = 1;
      ++res.num_inliers;
    }
  }
  return res;
}

Result<GeometricCheckResult> CheckEpipolarKnownPose(
    const std::vector<cv::KeyPoint>& keypoints_query, const Camera& camera_query,
    const std::vector<cv::KeyPoint>& keypoints_train, const Camera& camera_train,
    const std::vector<DescriptorMatch>& matches, const SE3d& T_query_train,
    const EpipolarCheckOptions& options) {
  std::vector<Vec2> uq, ut;
  NV_RETURN_IF_ERROR(KeypointsToPixels(keypoints_query, keypoints_train, matches, &uq, &ut)
                         .WithContext("CheckEpipolarKnownPose"));
  return CheckEpipolarKnownPose(uq, camera_query, ut, camera_train, T_query_train, options);
}

Result<GeometricCheckResult> CheckFundamentalRansac(const std::vector<Vec2>& uv_query,
                                                    const Camera& camera_query,
                                                    const std::vector<Vec2>& uv_train,
                                                    const Camera& camera_train,
                                                    const FundamentalRansacOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (uv_query.size() != uv_train.size())
    return InvalidArgumentError("CheckFundamentalRansac: " + std::to_string(uv_query.size()) +
                                " query points but " + std::to_string(uv_train.size()) +
                                " train points");
  NV_RETURN_IF_ERROR(CheckCameraValid(camera_query, "CheckFundamentalRansac: camera_query"));
  NV_RETURN_IF_ERROR(CheckCameraValid(camera_train, "CheckFundamentalRansac: camera_train"));
  const size_t n = uv_query.size();
  std::vector<Vec2> uq(n), ut(n);
  std::vector<uint8_t> usable(n, 0);
  std::vector<cv::Point2d> pq, pt;
  for (size_t i = 0; i < n; ++i) {
    Vec2 xq, xt;
    if (UndistortedPixel(camera_query, uv_query[i], &uq[i], &xq) &&
        UndistortedPixel(camera_train, uv_train[i], &ut[i], &xt)) {
      usable[i] = 1;
      pq.emplace_back(uq[i].x(), uq[i].y());
      pt.emplace_back(ut[i].x(), ut[i].y());
    }
  }
  if (static_cast<int>(pq.size()) < options.min_matches)
    return FailedPreconditionError("CheckFundamentalRansac: " + std::to_string(pq.size()) +
                                   " usable correspondences, need at least " +
                                   std::to_string(options.min_matches));
  cv::Mat F;
  try {
    // OpenCV: points2^T F points1 = 0, so points1 = train, points2 = query.
    F = cv::findFundamentalMat(pt, pq, cv::FM_RANSAC, options.threshold_px, options.confidence,
                               options.max_iterations);
  } catch (const cv::Exception& e) {
    return InternalError(std::string("CheckFundamentalRansac: cv::findFundamentalMat: ") +
                         e.what());
  }
  if (F.rows != 3 || F.cols != 3)
    return FailedPreconditionError(
        "CheckFundamentalRansac: RANSAC found no fundamental matrix for " +
        std::to_string(pq.size()) + " correspondences");
  GeometricCheckResult res;
  auto classify = [&](const cv::Mat& Fm) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) res.F_query_train(r, c) = Fm.at<double>(r, c);
    res.inliers.assign(n, 0);
    res.errors_px.assign(n, std::numeric_limits<double>::infinity());
    res.num_inliers = 0;
    for (size_t i = 0; i < n; ++i) {
      if (!usable[i]) continue;
      const double e = SymmetricEpipolarErrorPx(res.F_query_train, uq[i], ut[i]);
      res.errors_px[i] = e;
      if (e <= options.threshold_px) {
        res.inliers[i] = 1;
        ++res.num_inliers;
      }
    }
  };
  classify(F);
  // OpenCV's FM_RANSAC returns the model of its best minimal sample; refit it
  // by the normalized 8-point least squares on the inliers (Hartley 1997) and
  // reclassify while the inlier set grows (at most 3 rounds).
  for (int round = 0; round < 3 && res.num_inliers >= 8; ++round) {
    std::vector<cv::Point2d> iq, it;
    for (size_t i = 0; i < n; ++i)
      if (res.inliers[i]) {
        iq.emplace_back(uq[i].x(), uq[i].y());
        it.emplace_back(ut[i].x(), ut[i].y());
      }
    cv::Mat F_ls;
    try {
      F_ls = cv::findFundamentalMat(it, iq, cv::FM_8POINT);
    } catch (const cv::Exception&) {
      break;  // keep the RANSAC model
    }
    if (F_ls.rows != 3 || F_ls.cols != 3) break;
    const GeometricCheckResult before = res;
    classify(F_ls);
    if (res.num_inliers < before.num_inliers) {
      res = before;
      break;
    }
    if (res.inliers == before.inliers) break;
  }
  return res;
}

Result<GeometricCheckResult> CheckFundamentalRansac(
    const std::vector<cv::KeyPoint>& keypoints_query, const Camera& camera_query,
    const std::vector<cv::KeyPoint>& keypoints_train, const Camera& camera_train,
    const std::vector<DescriptorMatch>& matches, const FundamentalRansacOptions& options) {
  std::vector<Vec2> uq, ut;
  NV_RETURN_IF_ERROR(KeypointsToPixels(keypoints_query, keypoints_train, matches, &uq, &ut)
                         .WithContext("CheckFundamentalRansac"));
  return CheckFundamentalRansac(uq, camera_query, ut, camera_train, options);
}

std::vector<DescriptorMatch> SelectInliers(const std::vector<DescriptorMatch>& matches,
                                           const std::vector<uint8_t>& inliers) {
  std::vector<DescriptorMatch> out;
  for (size_t i = 0; i < matches.size() && i < inliers.size(); ++i)
    if (inliers[i]) out.push_back(matches[i]);
  return out;
}

}  // namespace nerfvins
