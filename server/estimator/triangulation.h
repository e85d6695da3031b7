// Triangulation of one point from several calibrated views.
//
// A view is a camera pose T_world_cam and the undistorted normalized
// coordinate z of the point in it, with a 2x2 whitening matrix W (W^T W is the
// information of z: W = sigma^-1 I for pixel noise, L^-1 for a full
// covariance L L^T). Views are the filter's clones (pose from the current
// estimate and the extrinsics) and, for the map update, fixed-pose rendered
// views that are not in the state.
//
// 1. Linear (DLT, Hartley & Zisserman 2003, sec. 12.2, in the inhomogeneous
//    form): in the frame of the anchor view a (the first one), with
//    p_i = R_i_a p + t_i_a, every view gives the two rows
//        (z_x r_i3 - r_i1) p = t_i1 - z_x t_i3,   (z_y r_i3 - r_i2) p = t_i2 - z_y t_i3
//    (r_ik the rows of R_i_a), solved by least squares (column-pivoting QR).
//    Its condition number sigma_max / sigma_min (singular values of the 2N x 3
//    system) must stay below `max_condition`.
// 2. Gauss-Newton on the anchored inverse depth f = (x/z, y/z, 1/z) of the
//    point in the anchor frame (well-conditioned for distant points; Civera et
//    al. 2008), minimizing sum_i |W_i (z_i - pi(p_i(f)))|^2 with step halving
//    when the cost rises.
// 3. Checks: depth in every view within [min_depth, max_depth]; parallax, the
//    largest angle between two rays to the point, at least min_parallax_deg;
//    the RMS whitened residual at most max_rms_sigma.
#pragma once

#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::estimator {

struct TriangulationOptions {
  /// Depth range in every view, m. 0 < min_depth < max_depth <= 1e6.
  double min_depth = 0.1;
  double max_depth = 60.0;
  /// Largest allowed condition number of the linear system. (1, 1e12].
  double max_condition = 1e4;
  /// Smallest parallax (largest angle between two rays), degrees. >= 0.
  double min_parallax_deg = 0.5;
  /// Gauss-Newton iterations, [0, 100] (0: linear solution only).
  int max_iterations = 10;
  /// Largest RMS whitened residual (in sigmas) after refinement. (0, 1e6].
  double max_rms_sigma = 5.0;

  /// Errors name "<prefix>.<field>".
  Status Validate(const std::string& prefix = "triangulation") const;
};

struct TriangulationView {
  SE3d T_world_cam;
  Vec2 z = Vec2::Zero();      ///< undistorted normalized coordinate
  Mat2 W = Mat2::Identity();  ///< whitening (W^T W = information)
};

enum class TriangulationFailure {
  kNone = 0,
  kTooFewViews,
  kIllConditioned,
  kBehindCamera,
  kTooClose,
  kTooFar,
  kLowParallax,
  kLargeResidual,
};
const char* TriangulationFailureName(TriangulationFailure f);

struct TriangulationResult {
  TriangulationFailure failure = TriangulationFailure::kNone;
  std::string message;  ///< why it failed (empty on success)
  Vec3 p_world = Vec3::Zero();
  double condition = 0;
  double parallax_deg = 0;
  double rms_sigma = 0;  ///< RMS of the whitened residuals
  int iterations = 0;
  bool ok() const { return failure == TriangulationFailure::kNone; }
};

TriangulationResult Triangulate(const std::vector<TriangulationView>& views,
                                const TriangulationOptions& options);

}  // namespace nerfvins::estimator
