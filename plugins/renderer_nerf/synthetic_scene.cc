#include "plugins/renderer_nerf/synthetic_scene.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace nerfvins::nerf {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
const Vec3 kRoomMin(-2.0, -2.0, 0.0), kRoomMax(2.0, 2.0, 2.5);
const Vec3 kTableMin(-0.6, -0.4, 0.0), kTableMax(0.6, 0.4, 0.75);
const Vec3 kCubeMin(-0.4, -0.15, 0.75), kCubeMax(-0.15, 0.1, 1.0);
const Vec3 kSphereC(0.25, 0.05, 0.93);
constexpr double kSphereR = 0.18;
const Vec3 kLight = Vec3(0.3, -0.5, 1.0).normalized();

struct Hit {
  double t = kInf;
  Vec3 n = Vec3::Zero();
  int material = -1;
};

// Ray against an axis-aligned box from outside; the normal of the entry face.
void HitBox(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi, int material, Hit* h) {
  double t0 = 0.0, t1 = kInf;
  int axis = -1;
  double sign = 0;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (o[a] < lo[a] || o[a] > hi[a]) return;
      continue;
    }
    double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
    double s = -1;
    if (ta > tb) {
      std::swap(ta, tb);
      s = 1;
    }
    if (ta > t0) {
      t0 = ta;
      axis = a;
      sign = s;
    }
    t1 = std::min(t1, tb);
  }
  if (axis < 0 || t0 > t1 || t0 <= 1e-9 || t0 >= h->t) return;
  h->t = t0;
  h->n = Vec3::Zero();
  h->n[axis] = sign;
  h->material = material;
}

// Ray from inside the room: the exit face.
void HitRoom(const Vec3& o, const Vec3& d, Hit* h) {
  double best = kInf;
  int axis = 0;
  double sign = 0;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) continue;
    const double t = d[a] > 0 ? (kRoomMax[a] - o[a]) / d[a] : (kRoomMin[a] - o[a]) / d[a];
    if (t > 0 && t < best) {
      best = t;
      axis = a;
      sign = d[a] > 0 ? -1 : 1;
    }
  }
  if (best >= h->t) return;
  h->t = best;
  h->n = Vec3::Zero();
  h->n[axis] = sign;
  // Materials: 0 floor, 1 ceiling, 2..5 walls.
  h->material = axis == 2 ? (sign > 0 ? 0 : 1) : 2 + axis * 2 + (sign > 0 ? 0 : 1);
}

void HitSphere(const Vec3& o, const Vec3& d, Hit* h) {
  const Vec3 oc = o - kSphereC;
  const double b = oc.dot(d), c = oc.squaredNorm() - kSphereR * kSphereR;
  const double disc = b * b - c;
  if (disc < 0) return;
  const double t = -b - std::sqrt(disc);
  if (t <= 1e-9 || t >= h->t) return;
  h->t = t;
  h->n = (o + t * d - kSphereC).normalized();
  h->material = 8;
}

double Checker(double u, double v, double size) {
  return (static_cast<int>(std::floor(u / size)) + static_cast<int>(std::floor(v / size))) & 1
             ? 1.0
             : 0.0;
}

Vec3 Mix(const Vec3& a, const Vec3& b, double t) { return a + (b - a) * t; }

// Albedo of material m at point p (RGB in [0, 1]).
Vec3 Albedo(int m, const Vec3& p) {
  switch (m) {
    case 0: {  // floor: checker tiles with a soft gradient
      const double c = Checker(p.x() + 2.0, p.y() + 2.0, 0.4);
      return Mix(Vec3(0.75, 0.7, 0.6), Vec3(0.3, 0.25, 0.22), c) *
             (0.85 + 0.15 * std::sin(1.3 * p.x()));
    }
    case 1:  // ceiling
      return Vec3(0.85, 0.85, 0.8) * (0.9 + 0.1 * std::cos(2.0 * p.x() + p.y()));
    case 9:  // table: wood-like stripes
      return Mix(Vec3(0.55, 0.35, 0.18), Vec3(0.35, 0.2, 0.1),
                 0.5 + 0.5 * std::sin(18.0 * p.x() + 3.0 * std::sin(4.0 * p.y())));
    case 10: {  // cube: coloured checker
      const double c = Checker(p.x() + p.z(), p.y() + p.z(), 0.1);
      return Mix(Vec3(0.9, 0.15, 0.1), Vec3(0.95, 0.85, 0.2), c);
    }
    case 8: {  // sphere: bands
      const Vec3 q = (p - kSphereC) / kSphereR;
      return Mix(Vec3(0.1, 0.3, 0.8), Vec3(0.9, 0.9, 0.95),
                 0.5 + 0.5 * std::sin(12.0 * q.z() + 4.0 * std::atan2(q.y(), q.x())));
    }
    default: {  // walls: per-wall hue, posters (squares) and stripes
      const double u = (m == 2 || m == 3) ? p.y() : p.x();
      const Vec3 base = m == 2   ? Vec3(0.7, 0.55, 0.5)
                        : m == 3 ? Vec3(0.5, 0.65, 0.55)
                        : m == 4 ? Vec3(0.55, 0.55, 0.75)
                                 : Vec3(0.75, 0.7, 0.45);
      Vec3 c = base * (0.8 + 0.2 * std::sin(5.0 * u + 2.0 * p.z()));
      // A poster: a 1.0 x 0.7 m rectangle with a coarse checker.
      if (std::abs(u - 0.3) < 0.5 && std::abs(p.z() - 1.4) < 0.35)
        c = Mix(Vec3(0.1, 0.1, 0.15), Vec3(0.95, 0.95, 0.9), Checker(u + 2.0, p.z(), 0.12));
      return c;
    }
  }
}

}  // namespace

void SyntheticBounds(Vec3* bmin, Vec3* bmax) {
  *bmin = kRoomMin;
  *bmax = kRoomMax;
}

Camera SyntheticCamera(const SyntheticSceneOptions& o) {
  const double f = 0.5 * o.width / std::tan(0.5 * o.hfov_deg * M_PI / 180.0);
  const Vec4 d = o.distortion ? Vec4(-0.05, 0.01, 0.0005, -0.0003) : Vec4::Zero();
  auto c =
      Camera::Create(o.width, o.height, f, f, 0.5 * (o.width - 1) + 0.3, 0.5 * (o.height - 1) - 0.2,
                     o.distortion ? DistortionModel::kRadtan : DistortionModel::kNone, d);
  return *c;
}

SE3d SyntheticPose(const SyntheticSceneOptions& o, int i) {
  const double a = 2.0 * M_PI * i / o.frames;
  const Vec3 target(0.0, 0.0, 0.8 + 0.1 * std::sin(3 * a));
  const Vec3 p(o.orbit_radius * std::cos(a), o.orbit_radius * std::sin(a) * 1.1,
               o.orbit_height + 0.15 * std::sin(2 * a + 0.5));
  const Vec3 z = (target - p).normalized();            // camera forward
  const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();  // right
  const Vec3 y = z.cross(x);                           // down
  Mat3 R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return SE3d(R, p);
}

void RenderSynthetic(const SE3d& T, const Camera& cam, cv::Mat* rgb, cv::Mat* depth,
                     int supersample) {
  *rgb = cv::Mat(cam.height(), cam.width(), CV_8UC3);
  if (depth) *depth = cv::Mat(cam.height(), cam.width(), CV_32F, cv::Scalar(0));
  const Mat3 R = T.R();
  const Vec3 o = T.p();
  const int S = std::max(1, supersample);
  // Colour and depth along the ray through image point (u, v).
  auto cast = [&](double u, double v, Vec3* colour, double* z) {
    Vec3 b;
    if (!cam.Unproject(Vec2(u, v), &b)) return false;
    const Vec3 d = R * b;
    Hit h;
    HitRoom(o, d, &h);
    HitBox(o, d, kTableMin, kTableMax, 9, &h);
    HitBox(o, d, kCubeMin, kCubeMax, 10, &h);
    HitSphere(o, d, &h);
    const Vec3 p = o + h.t * d;
    *colour = Albedo(h.material, p) * (0.55 + 0.45 * std::abs(h.n.dot(kLight)));
    *z = h.t * b.z();
    return true;
  };
  for (int v = 0; v < cam.height(); ++v)
    for (int u = 0; u < cam.width(); ++u) {
      Vec3 sum = Vec3::Zero();
      int n = 0;
      for (int sy = 0; sy < S; ++sy)
        for (int sx = 0; sx < S; ++sx) {
          Vec3 c;
          double z;
          if (cast(u - 0.5 + (sx + 0.5) / S, v - 0.5 + (sy + 0.5) / S, &c, &z)) {
            sum += c;
            ++n;
          }
        }
      cv::Vec3b& px = rgb->at<cv::Vec3b>(v, u);
      const Vec3 c = n ? Vec3(sum / n) : Vec3::Zero();
      for (int k = 0; k < 3; ++k)
        px[k] = static_cast<uint8_t>(std::lround(255.0 * std::min(1.0, std::max(0.0, c[k]))));
      Vec3 cc;
      double z;
      if (depth && cast(u, v, &cc, &z)) depth->at<float>(v, u) = static_cast<float>(z);
    }
}

Status WriteSyntheticMap(const std::string& dir, const SyntheticSceneOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "images", ec);
  if (ec) return InternalError("cannot create '" + dir + "/images': " + ec.message());
  const Camera cam = SyntheticCamera(o);
  std::vector<Keyframe> frames;
  for (int i = 0; i < o.frames; ++i) {
    Keyframe kf;
    kf.index = i;
    kf.camera = cam;
    kf.T_map_cam = SyntheticPose(o, i);
    kf.timestamp_ns = int64_t{1000000000} + int64_t{100000000} * i;
    char name[64];
    std::snprintf(name, sizeof(name), "images/%06d.png", i);
    kf.file_path = name;
    cv::Mat rgb, bgr;
    RenderSynthetic(kf.T_map_cam, cam, &rgb);
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    if (!cv::imwrite((fs::path(dir) / name).string(), bgr))
      return InternalError("cannot write image " + std::string(name));
    frames.push_back(std::move(kf));
  }
  Vec3 bmin, bmax;
  SyntheticBounds(&bmin, &bmax);
  // A little slack so the walls are inside the field, not on its faces.
  bmin -= Vec3::Constant(0.05);
  bmax += Vec3::Constant(0.05);
  return WriteTransformsJson((fs::path(dir) / "transforms.json").string(), frames,
                             o.write_bounds ? &bmin : nullptr, o.write_bounds ? &bmax : nullptr);
}

}  // namespace nerfvins::nerf
