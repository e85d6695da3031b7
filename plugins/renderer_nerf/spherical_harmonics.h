// Real spherical harmonics up to degree 3 (16 coefficients; "degree 4" in
// Mueller et al. 2022, i.e. 4 bands) of a unit direction d = (x, y, z), the
// view-direction encoding of the colour network. Orthonormal on the sphere:
// integral of Y_i Y_j over S^2 = delta_ij (checked by the unit test).
#pragma once

namespace nerfvins::nerf {

constexpr int kShCoefficients = 16;

/// out[0..15] = Y_lm(d), ordered l = 0..3, m = -l..l. d must be unit length.
inline void SphericalHarmonics16(float x, float y, float z, float* out) {
  const float xx = x * x, yy = y * y, zz = z * z;
  out[0] = 0.28209479177387814f;
  out[1] = -0.48860251190291987f * y;
  out[2] = 0.48860251190291987f * z;
  out[3] = -0.48860251190291987f * x;
  out[4] = 1.0925484305920792f * x * y;
  out[5] = -1.0925484305920792f * y * z;
  out[6] = 0.31539156525252005f * (3.0f * zz - 1.0f);
  out[7] = -1.0925484305920792f * x * z;
  out[8] = 0.5462742152960396f * (xx - yy);
  out[9] = -0.5900435899266435f * y * (3.0f * xx - yy);
  out[10] = 2.890611442640554f * x * y * z;
  out[11] = -0.4570457994644658f * y * (5.0f * zz - 1.0f);
  out[12] = 0.3731763325901154f * z * (5.0f * zz - 3.0f);
  out[13] = -0.4570457994644658f * x * (5.0f * zz - 1.0f);
  out[14] = 1.445305721320277f * z * (xx - yy);
  out[15] = -0.5900435899266435f * x * (xx - 3.0f * yy);
}

}  // namespace nerfvins::nerf
