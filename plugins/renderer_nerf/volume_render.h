// Emission-absorption volume rendering of one ray from point samples
// (Mildenhall et al. 2020, eq. 3; Max 1995):
//
//   alpha_i = 1 - exp(-sigma_i dt_i),   T_0 = 1,   T_{i+1} = T_i (1 - alpha_i)
//   w_i = T_i alpha_i,   C = sum_i w_i c_i + T_end c_bg,   A = 1 - T_end
//
// Samples are composited front to back; the ray stops after the first sample
// that brings T below min_transmittance (early termination; later samples are
// treated as absent, so forward and backward agree). Depth: sum_i w_i z_i
// (unnormalized expectation) and the median z where T first drops below 0.5.
//
// Gradient of C with respect to the samples (derived from the above):
//   dC/dc_i     = w_i
//   dC/dsigma_i = dt_i ( T_{i+1} c_i - (C - sum_{j<=i} w_j c_j) )
#pragma once

namespace nerfvins::nerf {

struct CompositeResult {
  float rgb[3] = {0, 0, 0};  ///< C including the background term
  float opacity = 0;         ///< 1 - T_end
  float depth_sum = 0;       ///< sum_i w_i z_i
  float median_depth = 0;    ///< z_i where T first falls below 0.5 (0 if never)
  int used = 0;              ///< samples composited before termination
};

/// sigma[n], rgb[3n] (interleaved), dt[n], z[n] (may be null: depth 0).
CompositeResult CompositeRay(const float* sigma, const float* rgb, const float* dt, const float* z,
                             int n, const float background[3], float min_transmittance);

/// Backward of CompositeRay for d loss / d C = d_color[3]: writes d loss /
/// d sigma_i (d_sigma[n]) and d loss / d c_i (d_rgb[3n]); entries past
/// `forward.used` are zero.
void CompositeRayBackward(const float* sigma, const float* rgb, const float* dt, int n,
                          const CompositeResult& forward, const float background[3],
                          const float d_color[3], float* d_sigma, float* d_rgb);

/// Distortion loss of Mip-NeRF 360 (Barron et al. 2022, eq. 15) of one ray's
/// weights, with intervals [t_i, t_i + dt_i] along the ray (model units):
///
///   L = sum_i sum_j w_i w_j |m_i - m_j| + 1/3 sum_i w_i^2 dt_i,   m_i = t_i + dt_i / 2
///
/// It is small when the weights concentrate on a short stretch of the ray
/// (a surface) and large for fog or floaters spread along it. Computed in
/// O(n) with prefix sums. Samples from `used` on are ignored (as in
/// CompositeRay). Returns L and adds scale * dL/dsigma_i to d_sigma[i]:
///   dL/dw_i = 2 sum_j w_j |m_i - m_j| + 2/3 w_i dt_i
///   dL/dsigma_k = dt_k (T_{k+1} dL/dw_k - sum_{i>k} w_i dL/dw_i)
float DistortionLoss(const float* sigma, const float* t, const float* dt, int used, float scale,
                     float* d_sigma);

}  // namespace nerfvins::nerf
