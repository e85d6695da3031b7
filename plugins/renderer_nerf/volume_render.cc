#include "plugins/renderer_nerf/volume_render.h"

#include <cmath>
#include <vector>

namespace nerfvins::nerf {

CompositeResult CompositeRay(const float* sigma, const float* rgb, const float* dt, const float* z,
                             int n, const float background[3], float min_transmittance) {
  CompositeResult r;
  float T = 1.0f;
  bool median_set = false;
  int i = 0;
  for (; i < n; ++i) {
    const float alpha = 1.0f - std::exp(-sigma[i] * dt[i]);
    const float w = T * alpha;
    r.rgb[0] += w * rgb[3 * i + 0];
    r.rgb[1] += w * rgb[3 * i + 1];
    r.rgb[2] += w * rgb[3 * i + 2];
    const float zi = z != nullptr ? z[i] : 0.0f;
    r.depth_sum += w * zi;
    T *= 1.0f - alpha;
    if (!median_set && T < 0.5f) {
      r.median_depth = zi;
      median_set = true;
    }
    if (T < min_transmittance) {
      ++i;
      break;
    }
  }
  r.used = i;
  for (int c = 0; c < 3; ++c) r.rgb[c] += T * background[c];
  r.opacity = 1.0f - T;
  return r;
}

void CompositeRayBackward(const float* sigma, const float* rgb, const float* dt, int n,
                          const CompositeResult& fwd, const float background[3],
                          const float d_color[3], float* d_sigma, float* d_rgb) {
  (void)background;  // enters through fwd.rgb (C includes T_end c_bg)
  float T = 1.0f;
  float prefix[3] = {0, 0, 0};  // sum_{j<=i} w_j c_j
  for (int i = 0; i < n; ++i) {
    if (i >= fwd.used) {
      d_sigma[i] = 0.0f;
      d_rgb[3 * i] = d_rgb[3 * i + 1] = d_rgb[3 * i + 2] = 0.0f;
      continue;
    }
    const float e = std::exp(-sigma[i] * dt[i]);
    const float w = T * (1.0f - e);
    const float T_next = T * e;
    float ds = 0.0f;
    for (int c = 0; c < 3; ++c) {
      const float ci = rgb[3 * i + c];
      prefix[c] += w * ci;
      d_rgb[3 * i + c] = w * d_color[c];
      ds += d_color[c] * (T_next * ci - (fwd.rgb[c] - prefix[c]));
    }
    d_sigma[i] = dt[i] * ds;
    T = T_next;
  }
}

float DistortionLoss(const float* sigma, const float* t, const float* dt, int n, float scale,
                     float* d_sigma) {
  if (n <= 0) return 0.0f;
  thread_local std::vector<double> w, T_next, m, g;
  w.resize(n);
  T_next.resize(n);
  m.resize(n);
  g.resize(n);
  double T = 1.0, W_total = 0.0, M_total = 0.0;
  for (int i = 0; i < n; ++i) {
    const double e = std::exp(-double(sigma[i]) * dt[i]);
    w[i] = T * (1.0 - e);
    T *= e;
    T_next[i] = T;
    m[i] = double(t[i]) + 0.5 * dt[i];
    W_total += w[i];
    M_total += w[i] * m[i];
  }
  // A_i = sum_j w_j |m_i - m_j| = m_i W_<i - M_<i + (M_>i - m_i W_>i) for sorted m.
  double loss = 0.0, W_before = 0.0, M_before = 0.0;
  for (int i = 0; i < n; ++i) {
    const double W_after = W_total - W_before - w[i], M_after = M_total - M_before - w[i] * m[i];
    const double A = m[i] * W_before - M_before + M_after - m[i] * W_after;
    loss += w[i] * A + w[i] * w[i] * dt[i] / 3.0;
    g[i] = 2.0 * A + 2.0 / 3.0 * w[i] * dt[i];
    W_before += w[i];
    M_before += w[i] * m[i];
  }
  // dL/dsigma_k = dt_k (T_{k+1} g_k - sum_{i>k} w_i g_i), suffix sum from the back.
  double suffix = 0.0;
  for (int k = n - 1; k >= 0; --k) {
    d_sigma[k] += static_cast<float>(scale * dt[k] * (T_next[k] * g[k] - suffix));
    suffix += w[k] * g[k];
  }
  return static_cast<float>(loss);
}

}  // namespace nerfvins::nerf
