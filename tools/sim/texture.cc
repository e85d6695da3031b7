#include "tools/sim/texture.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace nerfvins::sim {
namespace {

const char* const kWords[] = {
    "NERF",    "VINS",   "MSCKF",  "KALMAN",  "TABLE",  "ROBOT",  "AR",      "MAP",     "ORBIT",
    "IMU",     "CAMERA", "D455",   "FOCUS",   "DELTA",  "OMEGA",  "SIGMA",   "LAB",     "EXIT",
    "ROOM 42", "PUSH",   "PULL",   "NORTH",   "SOUTH",  "QUIET",  "DANGER",  "VOLTAGE", "SAFETY",
    "FIRST",   "COFFEE", "TEA",    "MILK",    "SUGAR",  "MONDAY", "FRIDAY",  "JUNE",    "APRIL",
    "ZEBRA",   "KIWI",   "MANGO",  "LEMON",   "PIXEL",  "VECTOR", "MATRIX",  "TENSOR",  "GRAPH",
    "NODE",    "EDGE",   "CORNER", "FEATURE", "TRACK",  "LOOP",   "CLOSURE", "GAUSS",   "NEWTON",
    "EULER",   "LIE",    "GROUP",  "SPLINE",  "KNOT",   "BASIS",  "HELLO",   "WORLD",   "RADIANCE",
    "FIELD",   "VOXEL",  "HASH",   "GRID",    "SAMPLE", "RAY",    "MARCH",   "DEPTH",   "COLOR",
    "ALPHA",   "BETA",   "GAMMA",  "THETA",   "PHI",    "PSI",    "RHO",     "TAU",     "OFFICE",
    "KITCHEN", "STUDIO", "GARAGE", "PARK",    "BRIDGE", "TOWER",  "RIVER",   "Q3 PLAN", "v2.0.1",
    "#17",     "No. 8",  "A-113",  "X7",      "42",     "2023",
};
constexpr int kNumWords = sizeof(kWords) / sizeof(kWords[0]);

const int kFonts[] = {cv::FONT_HERSHEY_SIMPLEX, cv::FONT_HERSHEY_DUPLEX,
                      cv::FONT_HERSHEY_COMPLEX, cv::FONT_HERSHEY_TRIPLEX,
                      cv::FONT_HERSHEY_PLAIN,   cv::FONT_HERSHEY_SCRIPT_SIMPLEX};

cv::Scalar Lerp(const cv::Scalar& a, const cv::Scalar& b, double t) {
  return a * (1.0 - t) + b * t;
}

}  // namespace

TexturePainter::TexturePainter(int width, int height, double texels_per_m, uint64_t seed)
    : img_(std::max(1, height), std::max(1, width), CV_8UC3, cv::Scalar(128, 128, 128)),
      tpm_(texels_per_m),
      rng_(seed) {}

int TexturePainter::Px(double metres) const {
  return std::max(1, static_cast<int>(std::lround(metres * tpm_)));
}

int TexturePainter::UniformInt(int lo, int hi_inclusive) {
  const int n = hi_inclusive - lo + 1;
  int v = lo + static_cast<int>(std::floor(rng_.Uniform() * n));
  return std::min(v, hi_inclusive);
}

cv::Scalar TexturePainter::RandomColor(double sat_lo, double sat_hi, double val_lo, double val_hi) {
  const double h = Uniform(0.0, 180.0);
  const double s = Uniform(sat_lo, sat_hi);
  const double v = Uniform(val_lo, val_hi);
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(h, s, v));
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return cv::Scalar(c[0], c[1], c[2]);
}

std::string TexturePainter::RandomWord() { return kWords[UniformInt(0, kNumWords - 1)]; }

cv::Rect TexturePainter::AreaOrAll(const cv::Rect& area) const {
  if (area.width <= 0 || area.height <= 0) return cv::Rect(0, 0, img_.cols, img_.rows);
  return area & cv::Rect(0, 0, img_.cols, img_.rows);
}

cv::Point TexturePainter::RandomPoint(const cv::Rect& area) {
  return cv::Point(area.x + UniformInt(0, std::max(0, area.width - 1)),
                   area.y + UniformInt(0, std::max(0, area.height - 1)));
}

cv::Mat TexturePainter::FractalNoise(double finest_m, int octaves, double persistence,
                                     double aspect) {
  const int W = img_.cols;
  const int H = img_.rows;
  cv::Mat sum(H, W, CV_32F, cv::Scalar(0));
  double amp = 1.0;
  double cell_m = finest_m;
  for (int o = 0; o < octaves; ++o) {
    const double cell_y = std::max(1.0, cell_m * tpm_);
    const double cell_x = std::max(1.0, cell_m * tpm_ * aspect);
    const int gw = static_cast<int>(std::ceil(W / cell_x)) + 4;
    const int gh = static_cast<int>(std::ceil(H / cell_y)) + 4;
    cv::Mat grid(gh, gw, CV_32F);
    for (int r = 0; r < gh; ++r)
      for (int c = 0; c < gw; ++c) grid.at<float>(r, c) = static_cast<float>(Uniform(-1.0, 1.0));
    cv::Mat up;
    const int uw = static_cast<int>(std::lround(gw * cell_x));
    const int uh = static_cast<int>(std::lround(gh * cell_y));
    cv::resize(grid, up, cv::Size(uw, uh), 0, 0, cv::INTER_CUBIC);
    const int ox = static_cast<int>(std::lround(2 * cell_x));
    const int oy = static_cast<int>(std::lround(2 * cell_y));
    sum += amp * up(cv::Rect(std::min(ox, uw - W), std::min(oy, uh - H), W, H));
    amp *= 1.0 / persistence;  // coarser octaves are stronger
    cell_m *= 2.2;
  }
  // Normalize to a robust [-1, 1]: divide by ~2.5 sigma.
  cv::Scalar mean, stddev;
  cv::meanStdDev(sum, mean, stddev);
  sum = (sum - mean[0]) / std::max(1e-6, 2.5 * stddev[0]);
  return sum;
}

void TexturePainter::FillNoise(const cv::Scalar& c0, const cv::Scalar& c1, const cv::Scalar& c2,
                               double finest_m, int octaves, double persistence, double aspect) {
  const cv::Mat n = FractalNoise(finest_m, octaves, persistence, aspect);
  for (int r = 0; r < img_.rows; ++r) {
    const float* np = n.ptr<float>(r);
    cv::Vec3b* ip = img_.ptr<cv::Vec3b>(r);
    for (int c = 0; c < img_.cols; ++c) {
      const double t = std::clamp(0.5 * (np[c] + 1.0), 0.0, 1.0);
      const cv::Scalar col = t < 0.5 ? Lerp(c0, c1, 2.0 * t) : Lerp(c1, c2, 2.0 * t - 1.0);
      ip[c] = cv::Vec3b(cv::saturate_cast<uchar>(col[0]), cv::saturate_cast<uchar>(col[1]),
                        cv::saturate_cast<uchar>(col[2]));
    }
  }
}

void TexturePainter::ModulateNoise(double amount, double finest_m, int octaves,
                                   double persistence) {
  const cv::Mat n = FractalNoise(finest_m, octaves, persistence);
  for (int r = 0; r < img_.rows; ++r) {
    const float* np = n.ptr<float>(r);
    cv::Vec3b* ip = img_.ptr<cv::Vec3b>(r);
    for (int c = 0; c < img_.cols; ++c) {
      const double f = 1.0 + amount * std::clamp(static_cast<double>(np[c]), -1.0, 1.0);
      for (int k = 0; k < 3; ++k) ip[c][k] = cv::saturate_cast<uchar>(ip[c][k] * f);
    }
  }
}

void TexturePainter::Gradient(const cv::Rect& rect_in, const cv::Scalar& a, const cv::Scalar& b,
                              double angle_rad) {
  const cv::Rect rect = AreaOrAll(rect_in);
  const double dx = std::cos(angle_rad);
  const double dy = std::sin(angle_rad);
  const double extent = std::abs(dx) * rect.width + std::abs(dy) * rect.height;
  const double x0 = rect.x + 0.5 * rect.width;
  const double y0 = rect.y + 0.5 * rect.height;
  for (int r = rect.y; r < rect.y + rect.height; ++r) {
    cv::Vec3b* ip = img_.ptr<cv::Vec3b>(r);
    for (int c = rect.x; c < rect.x + rect.width; ++c) {
      const double t =
          std::clamp(((c - x0) * dx + (r - y0) * dy) / std::max(1.0, extent) + 0.5, 0.0, 1.0);
      const cv::Scalar col = Lerp(a, b, t);
      ip[c] = cv::Vec3b(cv::saturate_cast<uchar>(col[0]), cv::saturate_cast<uchar>(col[1]),
                        cv::saturate_cast<uchar>(col[2]));
    }
  }
}

void TexturePainter::VoronoiTiles(double cell_m, const cv::Scalar& c0, const cv::Scalar& c1,
                                  const cv::Scalar& grout, double grout_m) {
  const double cell = std::max(4.0, cell_m * tpm_);
  const cv::Rect bounds(-static_cast<int>(2 * cell), -static_cast<int>(2 * cell),
                        img_.cols + static_cast<int>(4 * cell),
                        img_.rows + static_cast<int>(4 * cell));
  cv::Subdiv2D subdiv(bounds);
  const int nx = static_cast<int>(std::ceil(bounds.width / cell));
  const int ny = static_cast<int>(std::ceil(bounds.height / cell));
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = bounds.x + (i + 0.5 + Uniform(-0.4, 0.4)) * cell;
      const double y = bounds.y + (j + 0.5 + Uniform(-0.4, 0.4)) * cell;
      if (x > bounds.x + 1 && y > bounds.y + 1 && x < bounds.br().x - 1 && y < bounds.br().y - 1)
        subdiv.insert(cv::Point2f(static_cast<float>(x), static_cast<float>(y)));
    }
  }
  std::vector<std::vector<cv::Point2f>> facets;
  std::vector<cv::Point2f> centers;
  subdiv.getVoronoiFacetList(std::vector<int>(), facets, centers);
  img_.setTo(grout);
  const int grout_px = std::max(1, static_cast<int>(std::lround(grout_m * tpm_)));
  for (const auto& f : facets) {
    std::vector<cv::Point> poly;
    poly.reserve(f.size());
    for (const auto& p : f) poly.emplace_back(cvRound(p.x), cvRound(p.y));
    const cv::Scalar col = Lerp(c0, c1, Uniform(0.0, 1.0));
    cv::fillConvexPoly(img_, poly, col, cv::LINE_AA);
    cv::polylines(img_, std::vector<std::vector<cv::Point>>{poly}, true, grout, grout_px,
                  cv::LINE_AA);
  }
}

void TexturePainter::Shapes(int count, double min_m, double max_m, const cv::Rect& area_in) {
  const cv::Rect area = AreaOrAll(area_in);
  for (int i = 0; i < count; ++i) {
    const cv::Point c = RandomPoint(area);
    const double size = Uniform(min_m, max_m) * tpm_;
    const cv::Scalar col = RandomColor(40, 255, 20, 250);
    const bool filled = Uniform(0, 1) < 0.7;
    const int thick = filled ? cv::FILLED : std::max(1, static_cast<int>(size * 0.08));
    const int kind = UniformInt(0, 5);
    const double ang = Uniform(0.0, 2.0 * M_PI);
    switch (kind) {
      case 0:
        cv::circle(img_, c, std::max(1, static_cast<int>(size / 2)), col, thick, cv::LINE_AA);
        break;
      case 1:
        cv::ellipse(img_, c,
                    cv::Size(std::max(1, static_cast<int>(size / 2)),
                             std::max(1, static_cast<int>(size / 4))),
                    ang * 180.0 / M_PI, 0, 360, col, thick, cv::LINE_AA);
        break;
      case 2:
      case 3: {
        const double w = size, h = size * Uniform(0.3, 1.0);
        std::vector<cv::Point> poly;
        for (int k = 0; k < 4; ++k) {
          const double sx = (k == 0 || k == 3) ? -0.5 : 0.5;
          const double sy = (k < 2) ? -0.5 : 0.5;
          const double x = sx * w, y = sy * h;
          poly.emplace_back(cvRound(c.x + x * std::cos(ang) - y * std::sin(ang)),
                            cvRound(c.y + x * std::sin(ang) + y * std::cos(ang)));
        }
        if (filled)
          cv::fillConvexPoly(img_, poly, col, cv::LINE_AA);
        else
          cv::polylines(img_, std::vector<std::vector<cv::Point>>{poly}, true, col, thick,
                        cv::LINE_AA);
        break;
      }
      case 4: {
        std::vector<cv::Point> poly;
        for (int k = 0; k < 3; ++k) {
          const double a = ang + k * 2.0 * M_PI / 3.0 + Uniform(-0.4, 0.4);
          const double r = 0.5 * size * Uniform(0.6, 1.0);
          poly.emplace_back(cvRound(c.x + r * std::cos(a)), cvRound(c.y + r * std::sin(a)));
        }
        if (filled)
          cv::fillConvexPoly(img_, poly, col, cv::LINE_AA);
        else
          cv::polylines(img_, std::vector<std::vector<cv::Point>>{poly}, true, col, thick,
                        cv::LINE_AA);
        break;
      }
      default: {
        // Star or zig-zag polyline.
        std::vector<cv::Point> poly;
        const int n = UniformInt(4, 7);
        for (int k = 0; k < 2 * n; ++k) {
          const double a = ang + k * M_PI / n;
          const double r = 0.5 * size * ((k % 2 == 0) ? 1.0 : 0.45);
          poly.emplace_back(cvRound(c.x + r * std::cos(a)), cvRound(c.y + r * std::sin(a)));
        }
        if (filled)
          cv::fillPoly(img_, std::vector<std::vector<cv::Point>>{poly}, col, cv::LINE_AA);
        else
          cv::polylines(img_, std::vector<std::vector<cv::Point>>{poly}, false, col, thick,
                        cv::LINE_AA);
        break;
      }
    }
  }
}

void TexturePainter::TextAt(const std::string& text, cv::Point org, double height_m,
                            const cv::Scalar& color, int font, double thickness_rel) {
  const double h_px = std::max(4.0, height_m * tpm_);
  // getTextSize at scale 1 gives the cap height; scale to the requested height.
  int baseline = 0;
  const cv::Size s1 = cv::getTextSize("H", font, 1.0, 1, &baseline);
  const double scale = h_px / std::max(1, s1.height);
  const int thick = std::max(1, static_cast<int>(std::lround(h_px * thickness_rel)));
  cv::putText(img_, text, org, font, scale, color, thick, cv::LINE_AA);
}

void TexturePainter::Text(int count, double min_m, double max_m, const cv::Rect& area_in,
                          const cv::Scalar* color) {
  const cv::Rect area = AreaOrAll(area_in);
  for (int i = 0; i < count; ++i) {
    std::string s = RandomWord();
    if (Uniform(0, 1) < 0.4) s += " " + RandomWord();
    if (Uniform(0, 1) < 0.3) s += " " + std::to_string(UniformInt(0, 999));
    const cv::Scalar col = color ? *color : RandomColor(0, 255, 0, 200);
    const int font = kFonts[UniformInt(0, 5)];
    TextAt(s, RandomPoint(area), Uniform(min_m, max_m), col, font, Uniform(0.06, 0.16));
  }
}

void TexturePainter::CheckerPatches(int count, double min_cell_m, double max_cell_m,
                                    const cv::Rect& area_in) {
  const cv::Rect area = AreaOrAll(area_in);
  for (int i = 0; i < count; ++i) {
    const cv::Point c = RandomPoint(area);
    const double cell = Uniform(min_cell_m, max_cell_m) * tpm_;
    const int nx = UniformInt(3, 6);
    const int ny = UniformInt(3, 6);
    const double ang = Uniform(0.0, M_PI);
    const cv::Scalar a = RandomColor(0, 255, 0, 80);
    const cv::Scalar b = RandomColor(0, 120, 170, 255);
    for (int y = 0; y < ny; ++y) {
      for (int x = 0; x < nx; ++x) {
        std::vector<cv::Point> poly;
        const double xs[4] = {double(x), double(x + 1), double(x + 1), double(x)};
        const double ys[4] = {double(y), double(y), double(y + 1), double(y + 1)};
        for (int k = 0; k < 4; ++k) {
          const double px = (xs[k] - 0.5 * nx) * cell;
          const double py = (ys[k] - 0.5 * ny) * cell;
          poly.emplace_back(cvRound(c.x + px * std::cos(ang) - py * std::sin(ang)),
                            cvRound(c.y + px * std::sin(ang) + py * std::cos(ang)));
        }
        cv::fillConvexPoly(img_, poly, ((x + y) % 2 == 0) ? a : b, cv::LINE_AA);
      }
    }
  }
}

void TexturePainter::Barcode(const cv::Rect& rect_in) {
  const cv::Rect rect = AreaOrAll(rect_in);
  cv::rectangle(img_, rect, cv::Scalar(245, 245, 245), cv::FILLED);
  const int pad = std::max(1, rect.width / 20);
  int x = rect.x + pad;
  const int unit = std::max(1, rect.width / 70);
  bool black = true;
  while (x < rect.x + rect.width - pad) {
    const int w = unit * UniformInt(1, 4);
    if (black)
      cv::rectangle(img_,
                    cv::Rect(x, rect.y + pad, std::min(w, rect.x + rect.width - pad - x),
                             rect.height - 2 * pad),
                    cv::Scalar(15, 15, 15), cv::FILLED);
    x += w;
    black = !black;
  }
}

void TexturePainter::Papers(int count, double min_m, double max_m, const cv::Rect& area_in) {
  const cv::Rect area = AreaOrAll(area_in);
  for (int i = 0; i < count; ++i) {
    const cv::Point c = RandomPoint(area);
    const double w = Uniform(min_m, max_m) * tpm_;
    const double h = w * Uniform(1.2, 1.5);
    const double ang = Uniform(-0.6, 0.6);
    const cv::RotatedRect rr(c, cv::Size2f(static_cast<float>(w), static_cast<float>(h)),
                             static_cast<float>(ang * 180.0 / M_PI));
    cv::Point2f pts[4];
    rr.points(pts);
    std::vector<cv::Point> poly;
    for (const auto& p : pts) poly.emplace_back(cvRound(p.x), cvRound(p.y));
    const double shade = Uniform(215, 250);
    cv::fillConvexPoly(img_, poly, cv::Scalar(shade, shade, shade * Uniform(0.9, 1.0)),
                       cv::LINE_AA);
    // Text lines parallel to the paper's edges.
    const int lines = UniformInt(4, 9);
    const double line_h = h / (lines + 3);
    const double ca = std::cos(ang), sa = std::sin(ang);
    for (int l = 0; l < lines; ++l) {
      const double ly = -0.5 * h + (l + 2) * line_h;
      const double len = w * Uniform(0.4, 0.8);
      const double lx = -0.5 * w + 0.1 * w;
      const cv::Point p0(cvRound(c.x + lx * ca - ly * sa), cvRound(c.y + lx * sa + ly * ca));
      const cv::Point p1(cvRound(c.x + (lx + len) * ca - ly * sa),
                         cvRound(c.y + (lx + len) * sa + ly * ca));
      const int t = std::max(1, static_cast<int>(line_h * Uniform(0.25, 0.45)));
      cv::line(img_, p0, p1, l == 0 ? RandomColor(150, 255, 80, 200) : cv::Scalar(40, 40, 40), t,
               cv::LINE_AA);
    }
  }
}

void TexturePainter::Frame(double width_m, const cv::Scalar& color) {
  const int w = Px(width_m);
  cv::rectangle(img_, cv::Rect(0, 0, img_.cols, img_.rows), color, 2 * w);
}

}  // namespace nerfvins::sim
