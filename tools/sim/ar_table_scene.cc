#include "tools/sim/ar_table_scene.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "tools/sim/texture.h"

namespace nerfvins::sim {
namespace fs = std::filesystem;
namespace {

// Room box (inside).
constexpr double kRoomHalf = 3.5;
constexpr double kRoomHeight = 3.0;
// Whiteboard variant: centre of the board on the -x wall.
constexpr double kWhiteboardCentreY = -1.5;
constexpr double kWhiteboardCentreZ = 1.0;
// Table top (x, y) extent and thickness.
constexpr double kTableHalfX = 0.40;
constexpr double kTableHalfY = 0.80;
constexpr double kTableThickness = 0.04;

// Base seed of every texture; each surface adds its own index.
constexpr uint64_t kSceneSeed = 0x4E52465649ull;  // "NRFVI"

Vec3 TableCentre() { return Vec3(kOrbitCentreX, kOrbitCentreY, kTableTopZ); }

// ---------------------------------------------------------------------------
// Geometry builders
// ---------------------------------------------------------------------------

// Appends a planar rectangle centred at c spanned by unit vectors `right` and
// `up` (normal = right x up), half sizes (a, b), tessellated into nu x nv
// cells, mapping the uv rectangle [u0, u1] x [v0, v1] onto it.
void AddQuad(SceneMesh* m, const Vec3& c, const Vec3& right, const Vec3& up, double a, double b,
             double u0, double v0, double u1, double v1, int nu = 1, int nv = 1) {
  const int base = static_cast<int>(m->vertices.size());
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) {
      const double s = static_cast<double>(i) / nu;
      const double t = static_cast<double>(j) / nv;
      m->vertices.push_back(c + (2.0 * s - 1.0) * a * right + (2.0 * t - 1.0) * b * up);
      m->uvs.emplace_back(u0 + s * (u1 - u0), v0 + t * (v1 - v0));
    }
  }
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const int k00 = base + j * (nu + 1) + i;
      const int k10 = k00 + 1;
      const int k01 = k00 + (nu + 1);
      const int k11 = k01 + 1;
      m->faces.push_back({k00, k10, k11});
      m->faces.push_back({k00, k11, k01});
    }
  }
}

// Number of cells so that no cell is larger than `max_cell` metres.
int Cells(double extent, double max_cell) {
  return std::max(1, static_cast<int>(std::ceil(extent / max_cell)));
}

// UV rectangle of atlas cell (col, row) in a cols x rows grid, inset by a
// small padding so bilinear sampling does not bleed across cells.
struct UvRect {
  double u0, v0, u1, v1;
};
UvRect AtlasCell(int col, int row, int cols, int rows, int tex_w, int tex_h) {
  const double pu = 2.0 / tex_w;
  const double pv = 2.0 / tex_h;
  return {static_cast<double>(col) / cols + pu, static_cast<double>(row) / rows + pv,
          static_cast<double>(col + 1) / cols - pu, static_cast<double>(row + 1) / rows - pv};
}

// A box of half sizes h (in its own axes), rotated by yaw about z and centred
// at c. Faces use a 3 x 2 atlas: (0,0) +x, (1,0) -x, (2,0) +y, (0,1) -y,
// (1,1) +z (top), (2,1) -z (bottom). Texture rows are top-down in the image,
// so atlas row 0 is the lower half of the image (OBJ v up).
void AddBox(SceneMesh* m, const Vec3& c, const Vec3& h, double yaw, int tex_w, int tex_h,
            double max_cell = 0.5, bool with_top = true) {
  const Mat3 R = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 X = R.col(0), Y = R.col(1), Z = R.col(2);
  struct Face {
    Vec3 n, right, up;
    double a, b;
    int col, row;
  };
  const Face faces[6] = {
      {X, Y, Z, h.y(), h.z(), 0, 0},  {-X, -Y, Z, h.y(), h.z(), 1, 0},
      {Y, -X, Z, h.x(), h.z(), 2, 0}, {-Y, X, Z, h.x(), h.z(), 0, 1},
      {Z, X, Y, h.x(), h.y(), 1, 1},  {-Z, X, -Y, h.x(), h.y(), 2, 1},
  };
  for (const Face& f : faces) {
    if (!with_top && f.n.z() > 0.5) continue;
    const double depth =
        std::abs(f.n.dot(X)) * h.x() + std::abs(f.n.dot(Y)) * h.y() + std::abs(f.n.dot(Z)) * h.z();
    const Vec3 centre = c + depth * f.n;
    const UvRect uv = AtlasCell(f.col, f.row, 3, 2, tex_w, tex_h);
    AddQuad(m, centre, f.right, f.up, f.a, f.b, uv.u0, uv.v0, uv.u1, uv.v1,
            Cells(2 * f.a, max_cell), Cells(2 * f.b, max_cell));
  }
}

// A vertical cylinder (prism with `sides` sides) of radius r from z0 to
// z0 + height, centred at (cx, cy). The side maps to uv v in [0.25, 1], the
// caps to two discs in the lower quarter of the texture.
void AddCylinder(SceneMesh* m, const Vec3& base_centre, double r, double height, int sides,
                 int tex_w, int tex_h) {
  const double pu = 2.0 / tex_w, pv = 2.0 / tex_h;
  const int base = static_cast<int>(m->vertices.size());
  for (int i = 0; i <= sides; ++i) {
    const double a = 2.0 * M_PI * i / sides;
    const Vec3 d(std::cos(a), std::sin(a), 0.0);
    const double u = pu + (1.0 - 2.0 * pu) * static_cast<double>(i) / sides;
    m->vertices.push_back(base_centre + r * d);
    m->uvs.emplace_back(u, 0.25 + pv);
    m->vertices.push_back(base_centre + r * d + Vec3(0, 0, height));
    m->uvs.emplace_back(u, 1.0 - pv);
  }
  for (int i = 0; i < sides; ++i) {
    const int b0 = base + 2 * i, t0 = b0 + 1, b1 = b0 + 2, t1 = b0 + 3;
    m->faces.push_back({b0, b1, t1});
    m->faces.push_back({b0, t1, t0});
  }
  // Caps: disc centres at uv (0.25, 0.125) (bottom) and (0.75, 0.125) (top).
  for (int cap = 0; cap < 2; ++cap) {
    const double z = cap == 0 ? 0.0 : height;
    const double cu = cap == 0 ? 0.25 : 0.75;
    const double cv = 0.125;
    const double ru = 0.25 - 2 * pu, rv = 0.125 - 2 * pv;
    const int centre = static_cast<int>(m->vertices.size());
    m->vertices.push_back(base_centre + Vec3(0, 0, z));
    m->uvs.emplace_back(cu, cv);
    for (int i = 0; i <= sides; ++i) {
      const double a = 2.0 * M_PI * i / sides;
      m->vertices.push_back(base_centre + Vec3(r * std::cos(a), r * std::sin(a), z));
      m->uvs.emplace_back(cu + ru * std::cos(a), cv + rv * std::sin(a));
    }
    for (int i = 0; i < sides; ++i) m->faces.push_back({centre, centre + 1 + i, centre + 2 + i});
  }
}

// A square pyramid (base half size h, height ht) with its base centred at c.
// The four sides map to four quarters of the texture width (upper 3/4 of the
// height), the base to the lower quarter.
void AddPyramid(SceneMesh* m, const Vec3& c, double h, double ht, double yaw) {
  const Mat3 R = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 corners[4] = {c + R * Vec3(h, h, 0), c + R * Vec3(-h, h, 0), c + R * Vec3(-h, -h, 0),
                           c + R * Vec3(h, -h, 0)};
  const Vec3 apex = c + Vec3(0, 0, ht);
  for (int k = 0; k < 4; ++k) {
    const int base = static_cast<int>(m->vertices.size());
    const double u0 = 0.25 * k + 0.01, u1 = 0.25 * (k + 1) - 0.01;
    m->vertices.push_back(corners[k]);
    m->uvs.emplace_back(u0, 0.26);
    m->vertices.push_back(corners[(k + 1) % 4]);
    m->uvs.emplace_back(u1, 0.26);
    m->vertices.push_back(apex);
    m->uvs.emplace_back(0.5 * (u0 + u1), 0.99);
    m->faces.push_back({base, base + 1, base + 2});
  }
  const int base = static_cast<int>(m->vertices.size());
  for (int k = 0; k < 4; ++k) {
    m->vertices.push_back(corners[k]);
    m->uvs.emplace_back(k == 0 || k == 3 ? 0.74 : 0.26, k < 2 ? 0.24 : 0.01);
  }
  m->faces.push_back({base, base + 1, base + 2});
  m->faces.push_back({base, base + 2, base + 3});
}

// ---------------------------------------------------------------------------
// Textures
// ---------------------------------------------------------------------------

cv::Scalar Bgr(double r, double g, double b) { return cv::Scalar(b, g, r); }

cv::Mat FloorTexture() {
  const double size = 2 * kRoomHalf;
  TexturePainter p(1536, 1536, 1536 / size, kSceneSeed + 1);
  p.VoronoiTiles(0.30, Bgr(95, 80, 65), Bgr(185, 170, 145), Bgr(45, 40, 38), 0.012);
  p.ModulateNoise(0.35, 0.015, 5, 0.6);
  p.Shapes(260, 0.04, 0.25);
  p.CheckerPatches(30, 0.02, 0.05);
  p.Papers(40, 0.15, 0.30);
  p.Text(120, 0.03, 0.12);
  p.ModulateNoise(0.15, 0.012, 3, 0.7);
  return p.Result();
}

cv::Mat CeilingTexture() {
  const double size = 2 * kRoomHalf;
  TexturePainter p(1024, 1024, 1024 / size, kSceneSeed + 2);
  p.FillNoise(Bgr(170, 170, 165), Bgr(205, 205, 200), Bgr(235, 235, 230), 0.02, 5, 0.6);
  // Ceiling tiles: a grid whose lines are jittered per tile, each tile with
  // its own brightness (not exactly periodic).
  const int tiles = 12;
  const double tile = p.width() / static_cast<double>(tiles);
  for (int j = 0; j < tiles; ++j) {
    for (int i = 0; i < tiles; ++i) {
      const cv::Rect r(static_cast<int>(i * tile + p.Uniform(1, 4)),
                       static_cast<int>(j * tile + p.Uniform(1, 4)),
                       static_cast<int>(tile - p.Uniform(3, 7)),
                       static_cast<int>(tile - p.Uniform(3, 7)));
      const double k = p.Uniform(0.8, 1.1);
      cv::Mat roi = p.image()(r);
      roi.convertTo(roi, -1, k, 0);
      cv::rectangle(p.image(), r, Bgr(120, 120, 118), 2, cv::LINE_AA);
    }
  }
  // Lamps and vents.
  for (int k = 0; k < 8; ++k) {
    const cv::Point c(p.UniformInt(60, p.width() - 160), p.UniformInt(60, p.height() - 100));
    cv::rectangle(p.image(), cv::Rect(c.x, c.y, p.Px(1.2), p.Px(0.3)), Bgr(250, 250, 240),
                  cv::FILLED);
    cv::rectangle(p.image(), cv::Rect(c.x, c.y, p.Px(1.2), p.Px(0.3)), Bgr(90, 90, 90), 3);
  }
  p.Shapes(60, 0.05, 0.3);
  p.Text(30, 0.05, 0.15);
  p.ModulateNoise(0.1, 0.015, 3);
  return p.Result();
}

// Wall texture: 7 m x 3 m. `index` selects the palette and seed.
cv::Mat WallTexture(int index) {
  const double w = 2 * kRoomHalf, h = kRoomHeight;
  const int W = 1536;
  const int H = static_cast<int>(std::lround(W * h / w));
  TexturePainter p(W, H, W / w, kSceneSeed + 10 + index);
  const cv::Scalar palettes[4][3] = {
      {Bgr(150, 160, 175), Bgr(195, 200, 210), Bgr(230, 230, 235)},
      {Bgr(170, 150, 120), Bgr(210, 195, 165), Bgr(240, 230, 210)},
      {Bgr(130, 165, 140), Bgr(185, 210, 190), Bgr(225, 240, 225)},
      {Bgr(175, 140, 150), Bgr(215, 190, 195), Bgr(240, 225, 228)},
  };
  p.FillNoise(palettes[index][0], palettes[index][1], palettes[index][2], 0.015, 6, 0.6);
  // Wainscot: a wood band along the bottom (texture rows are top-down).
  const int band = p.Px(0.9);
  {
    TexturePainter wood(W, band, W / w, kSceneSeed + 20 + index);
    wood.FillNoise(Bgr(70, 45, 25), Bgr(120, 80, 45), Bgr(170, 120, 70), 0.01, 5, 0.6, 6.0);
    wood.Shapes(40, 0.03, 0.12);
    wood.image().copyTo(p.image()(cv::Rect(0, H - band, W, band)));
  }
  cv::line(p.image(), cv::Point(0, H - band), cv::Point(W, H - band), Bgr(50, 35, 20), p.Px(0.03));
  // Gradients, shapes, text, checker patches.
  for (int k = 0; k < 6; ++k) {
    const cv::Rect r(p.UniformInt(0, W - p.Px(1.0)), p.UniformInt(0, H - band - p.Px(0.6)),
                     p.Px(p.Uniform(0.4, 1.0)), p.Px(p.Uniform(0.3, 0.6)));
    p.Gradient(r, p.RandomColor(), p.RandomColor(), p.Uniform(0, 2 * M_PI));
  }
  p.Shapes(220, 0.04, 0.3);
  p.CheckerPatches(18, 0.03, 0.07);
  p.Text(90, 0.04, 0.18);
  // A light switch, sockets and a clock: high-contrast small structures.
  for (int k = 0; k < 5; ++k) {
    const cv::Rect r(p.UniformInt(0, W - 40), p.UniformInt(H - band - p.Px(0.6), H - p.Px(0.2)),
                     p.Px(0.09), p.Px(0.09));
    cv::rectangle(p.image(), r, Bgr(245, 245, 245), cv::FILLED);
    cv::rectangle(p.image(), r, Bgr(40, 40, 40), 2);
    cv::circle(p.image(), (r.tl() + r.br()) / 2, p.Px(0.02), Bgr(30, 30, 30), cv::FILLED);
  }
  p.ModulateNoise(0.12, 0.012, 3);
  return p.Result();
}

cv::Mat PosterTexture(int index, double w_m, double h_m) {
  const int W = 512;
  const int H = static_cast<int>(std::lround(W * h_m / w_m));
  TexturePainter p(W, H, W / w_m, kSceneSeed + 100 + index);
  p.Gradient(cv::Rect(0, 0, W, H), p.RandomColor(60, 255, 120, 255),
             p.RandomColor(60, 255, 40, 200), p.Uniform(0, 2 * M_PI));
  p.ModulateNoise(0.2, 0.008, 5);
  // A "photo": fractal noise with its own colour ramp.
  {
    const cv::Rect r(p.Px(0.05), p.Px(0.15), W - 2 * p.Px(0.05), H / 3);
    TexturePainter photo(r.width, r.height, W / w_m, kSceneSeed + 150 + index);
    photo.FillNoise(photo.RandomColor(), photo.RandomColor(), photo.RandomColor(), 0.006, 6, 0.65);
    photo.Shapes(25, 0.02, 0.12);
    photo.image().copyTo(p.image()(r));
    cv::rectangle(p.image(), r, Bgr(20, 20, 20), 3);
  }
  p.Shapes(40, 0.02, 0.15, cv::Rect(0, H / 2, W, H / 2));
  const cv::Scalar black = Bgr(15, 15, 15);
  p.TextAt(p.RandomWord(), cv::Point(p.Px(0.05), p.Px(0.11)), 0.07, black, cv::FONT_HERSHEY_DUPLEX,
           0.15);
  p.Text(14, 0.015, 0.04, cv::Rect(0, H / 2, W, H / 2));
  p.CheckerPatches(2, 0.01, 0.025, cv::Rect(0, H / 2, W, H / 2));
  p.Barcode(cv::Rect(W - p.Px(0.18), H - p.Px(0.1), p.Px(0.15), p.Px(0.07)));
  p.Frame(0.015, Bgr(25, 25, 25));
  return p.Result();
}

cv::Mat WoodTexture(int W, int H, double tpm, uint64_t seed, double dark) {
  TexturePainter p(W, H, tpm, seed);
  p.FillNoise(Bgr(110 * dark, 70 * dark, 40 * dark), Bgr(160 * dark, 110 * dark, 65 * dark),
              Bgr(200 * dark, 150 * dark, 95 * dark), 0.004, 6, 0.6, 5.0);
  p.ModulateNoise(0.25, 0.003, 4);
  return p.Result();
}

// The table-top surface: 0.8 x 1.6 m at ~1 mm per texel, wood with papers,
// coasters, notes and small checker patches on it.
cv::Mat TableSurfaceTexture() {
  const double tpm = 960.0;
  const int W = static_cast<int>(std::lround(2 * kTableHalfX * tpm));
  const int H = static_cast<int>(std::lround(2 * kTableHalfY * tpm));
  TexturePainter top(W, H, tpm, kSceneSeed + 31);
  WoodTexture(W, H, tpm, kSceneSeed + 32, 1.0).copyTo(top.image());
  top.Papers(7, 0.12, 0.2);
  top.Shapes(70, 0.015, 0.08);
  top.Text(40, 0.01, 0.03);
  top.CheckerPatches(8, 0.008, 0.02);
  top.ModulateNoise(0.1, 0.002, 3);
  return top.Result();
}

cv::Mat PackageTexture(int index) {
  const int W = 768, H = 512;
  TexturePainter p(W, H, 1500.0, kSceneSeed + 200 + index);
  p.Gradient(cv::Rect(0, 0, W, H), p.RandomColor(100, 255, 120, 255),
             p.RandomColor(100, 255, 60, 220), p.Uniform(0, 2 * M_PI));
  p.ModulateNoise(0.25, 0.002, 5);
  // One "design" per atlas cell so every face differs.
  for (int cell = 0; cell < 6; ++cell) {
    const cv::Rect r((cell % 3) * W / 3, (cell / 3) * H / 2, W / 3, H / 2);
    p.Shapes(10, 0.008, 0.05, r);
    p.Text(4, 0.006, 0.02, r);
    p.TextAt(p.RandomWord(), cv::Point(r.x + 10, r.y + r.height / 2), 0.018, Bgr(250, 250, 250),
             cv::FONT_HERSHEY_TRIPLEX, 0.15);
    if (cell % 2 == 0)
      p.Barcode(cv::Rect(r.x + r.width / 2, r.y + r.height * 3 / 4, r.width / 3, r.height / 6));
    p.CheckerPatches(1, 0.002, 0.005, r);
    cv::rectangle(p.image(), r, Bgr(20, 20, 20), 3);
  }
  return p.Result();
}

cv::Mat BookTexture(int index) {
  const int W = 768, H = 512;
  TexturePainter p(W, H, 1500.0, kSceneSeed + 300 + index);
  const cv::Scalar cover = p.RandomColor(120, 255, 60, 200);
  p.image().setTo(cover);
  p.ModulateNoise(0.3, 0.002, 5);
  // Page edges on the side cells (+x, -x, -y = cells 0, 1, 3) with fine
  // irregular lines; covers on top / bottom (cells 4, 5); spine = +y (cell 2).
  const int pages[3] = {0, 1, 3};
  for (int c : pages) {
    const cv::Rect r((c % 3) * W / 3, (c / 3) * H / 2, W / 3, H / 2);
    cv::Mat roi = p.image()(r);
    roi.setTo(Bgr(235, 228, 205));
    for (int k = 0; k < 60; ++k) {
      const int y = p.UniformInt(0, r.height - 1);
      cv::line(roi, cv::Point(0, y), cv::Point(r.width, y + p.UniformInt(-3, 3)),
               Bgr(170, 160, 140), 1, cv::LINE_AA);
    }
  }
  for (int c : {2, 4, 5}) {
    const cv::Rect r((c % 3) * W / 3, (c / 3) * H / 2, W / 3, H / 2);
    p.Shapes(8, 0.01, 0.06, r);
    p.TextAt(p.RandomWord(), cv::Point(r.x + 8, r.y + r.height / 3), 0.02, Bgr(245, 240, 220),
             cv::FONT_HERSHEY_COMPLEX, 0.12);
    p.Text(3, 0.006, 0.012, r);
  }
  return p.Result();
}

cv::Mat CanTexture(int index) {
  const int W = 1024, H = 512;
  TexturePainter p(W, H, 2000.0, kSceneSeed + 400 + index);
  // Label (upper 3/4 of the image = v in [0.25, 1]).
  const cv::Rect label(0, 0, W, H * 3 / 4);
  p.Gradient(label, p.RandomColor(150, 255, 100, 255), p.RandomColor(150, 255, 100, 255), 0.3);
  p.Shapes(30, 0.005, 0.03, label);
  p.Text(10, 0.005, 0.015, label);
  p.TextAt(p.RandomWord(), cv::Point(W / 8, H * 3 / 8), 0.02, Bgr(250, 250, 250),
           cv::FONT_HERSHEY_DUPLEX, 0.15);
  p.Barcode(cv::Rect(W * 3 / 4, H / 2, W / 8, H / 8));
  // Caps: brushed metal with a ring.
  const cv::Rect caps(0, H * 3 / 4, W, H / 4);
  TexturePainter metal(caps.width, caps.height, 2000.0, kSceneSeed + 450 + index);
  metal.FillNoise(Bgr(110, 110, 115), Bgr(170, 170, 175), Bgr(215, 215, 220), 0.001, 4, 0.6);
  for (int k = 0; k < 2; ++k) {
    const cv::Point c(caps.width / 4 + k * caps.width / 2, caps.height / 2);
    cv::ellipse(metal.image(), c, cv::Size(caps.width / 5, caps.height * 2 / 5), 0, 0, 360,
                Bgr(60, 60, 65), 3, cv::LINE_AA);
    cv::ellipse(metal.image(), c + cv::Point(caps.width / 16, 0),
                cv::Size(caps.width / 20, caps.height / 10), 0, 0, 360, Bgr(40, 40, 40), cv::FILLED,
                cv::LINE_AA);
  }
  metal.image().copyTo(p.image()(caps));
  p.ModulateNoise(0.1, 0.001, 3);
  return p.Result();
}

cv::Mat PyramidTexture() {
  const int W = 1024, H = 512;
  TexturePainter p(W, H, 3000.0, kSceneSeed + 500);
  for (int k = 0; k < 4; ++k) {
    const cv::Rect r(k * W / 4, 0, W / 4, H * 3 / 4);
    p.Gradient(r, p.RandomColor(), p.RandomColor(), p.Uniform(0, 2 * M_PI));
    p.Shapes(12, 0.004, 0.02, r);
    p.Text(3, 0.004, 0.01, r);
  }
  p.ModulateNoise(0.2, 0.001, 4);
  return p.Result();
}

cv::Mat LegTexture() { return WoodTexture(384, 256, 1500.0, kSceneSeed + 600, 0.6); }

cv::Mat MarkerTexture() {
  // 2 x 2 checker occupying the middle 2/3 of a white quad; the saddle point
  // (the marker's position) is at the texture centre (uv 0.5, 0.5).
  const int N = 192;
  cv::Mat t(N, N, CV_8UC3, cv::Scalar(255, 255, 255));
  const int q0 = N / 6, mid = N / 2, q1 = N - N / 6;
  cv::rectangle(t, cv::Rect(q0, q0, mid - q0, mid - q0), cv::Scalar(0, 0, 0), cv::FILLED);
  cv::rectangle(t, cv::Rect(mid, mid, q1 - mid, q1 - mid), cv::Scalar(0, 0, 0), cv::FILLED);
  return t;
}

cv::Mat WhiteboardTexture() {
  const double w = 1.5;  // x 1.0 m
  const int W = 1200, H = 800;
  TexturePainter p(W, H, W / w, kSceneSeed + 700);
  p.FillNoise(Bgr(232, 234, 236), Bgr(242, 243, 245), Bgr(250, 250, 252), 0.01, 4, 0.6);
  const cv::Scalar inks[4] = {Bgr(20, 30, 160), Bgr(190, 25, 25), Bgr(20, 20, 20),
                              Bgr(20, 130, 40)};
  // A diagram: boxes with labels connected by arrows, a plot, equations.
  std::vector<cv::Point> centres;
  for (int k = 0; k < 6; ++k) {
    const cv::Point c(p.UniformInt(p.Px(0.15), W - p.Px(0.35)),
                      p.UniformInt(p.Px(0.12), H - p.Px(0.2)));
    centres.push_back(c);
    const cv::Scalar ink = inks[k % 4];
    cv::rectangle(p.image(), cv::Rect(c.x, c.y, p.Px(0.22), p.Px(0.1)), ink, 3, cv::LINE_AA);
    p.TextAt(p.RandomWord(), cv::Point(c.x + p.Px(0.02), c.y + p.Px(0.07)), 0.04, ink,
             cv::FONT_HERSHEY_SCRIPT_SIMPLEX, 0.12);
  }
  for (size_t k = 1; k < centres.size(); ++k)
    cv::arrowedLine(p.image(), centres[k - 1] + cv::Point(p.Px(0.11), p.Px(0.1)),
                    centres[k] + cv::Point(p.Px(0.11), 0), inks[k % 4], 3, cv::LINE_AA, 0, 0.05);
  // A hand-drawn plot.
  const cv::Point o(p.Px(0.9), p.Px(0.85));
  cv::line(p.image(), o, o + cv::Point(p.Px(0.5), 0), inks[2], 3, cv::LINE_AA);
  cv::line(p.image(), o, o - cv::Point(0, p.Px(0.4)), inks[2], 3, cv::LINE_AA);
  std::vector<cv::Point> curve;
  for (int i = 0; i <= 40; ++i) {
    const double x = i / 40.0;
    curve.emplace_back(o.x + cvRound(x * p.Px(0.48)),
                       o.y - cvRound(p.Px(0.35) * (0.5 + 0.4 * std::sin(7 * x) * std::exp(-x))));
  }
  cv::polylines(p.image(), std::vector<std::vector<cv::Point>>{curve}, false, inks[1], 3,
                cv::LINE_AA);
  p.TextAt("x(t) = R(t) p + t", cv::Point(p.Px(0.08), H - p.Px(0.06)), 0.05, inks[0],
           cv::FONT_HERSHEY_SCRIPT_SIMPLEX, 0.1);
  p.Text(12, 0.025, 0.05, cv::Rect(0, 0, W, H), &inks[2]);
  p.Frame(0.03, Bgr(160, 160, 165));
  return p.Result();
}

// ---------------------------------------------------------------------------
// Scene assembly
// ---------------------------------------------------------------------------

SceneMesh MakeMesh(const std::string& name, cv::Mat texture) {
  SceneMesh m;
  m.name = name;
  m.texture_bgr = std::move(texture);
  return m;
}

struct MarkerSpec {
  std::string name;
  Vec3 p;         // saddle point
  Vec3 normal;    // outward
  Vec3 up;        // in-plane "up" of the texture
  double size;    // checker side
  bool on_table;  // moves with the table
};

std::vector<MarkerSpec> MarkerSpecs() {
  const Vec3 c(kOrbitCentreX, kOrbitCentreY, 0.0);
  const double eps = 0.004;  // offset from the host surface (no z-fighting)
  const double top = kTableTopZ + eps;
  std::vector<MarkerSpec> m = {
      {"marker_floor_px", c + Vec3(1.25, 0.1, eps), Vec3::UnitZ(), Vec3::UnitY(), 0.2, false},
      {"marker_floor_nx", c + Vec3(-1.3, -0.2, eps), Vec3::UnitZ(), Vec3::UnitY(), 0.2, false},
      {"marker_floor_py", c + Vec3(0.2, 1.55, eps), Vec3::UnitZ(), Vec3::UnitY(), 0.2, false},
      {"marker_floor_ny", c + Vec3(-0.15, -1.6, eps), Vec3::UnitZ(), Vec3::UnitY(), 0.2, false},
      {"marker_table_a", Vec3(c.x() + 0.30, c.y() + 0.72, top), Vec3::UnitZ(), Vec3::UnitY(), 0.07,
       true},
      {"marker_table_b", Vec3(c.x() - 0.30, c.y() - 0.72, top), Vec3::UnitZ(), Vec3::UnitY(), 0.07,
       true},
      {"marker_table_c", Vec3(c.x() - 0.30, c.y() + 0.72, top), Vec3::UnitZ(), Vec3::UnitY(), 0.07,
       true},
      {"marker_table_d", Vec3(c.x() + 0.30, c.y() - 0.72, top), Vec3::UnitZ(), Vec3::UnitY(), 0.07,
       true},
      {"marker_wall_px", Vec3(kRoomHalf - eps, 1.0, 1.2), -Vec3::UnitX(), Vec3::UnitZ(), 0.4,
       false},
      {"marker_wall_nx", Vec3(-kRoomHalf + eps, 1.55, 1.2), Vec3::UnitX(), Vec3::UnitZ(), 0.4,
       false},
      {"marker_wall_py", Vec3(-0.9, kRoomHalf - eps, 1.2), -Vec3::UnitY(), Vec3::UnitZ(), 0.4,
       false},
      {"marker_wall_ny", Vec3(0.9, -kRoomHalf + eps, 1.2), Vec3::UnitY(), Vec3::UnitZ(), 0.4,
       false},
  };
  return m;
}

struct PosterSpec {
  int wall;  // 0: +x, 1: -x, 2: +y, 3: -y
  double s;  // horizontal position along the wall's "right" axis
  double z;  // centre height
  double w, h;
};

// Wall frames: centre of the wall plane and its inward normal / right / up.
void WallFrame(int wall, Vec3* centre, Vec3* normal, Vec3* right) {
  const Vec3 up = Vec3::UnitZ();
  switch (wall) {
    case 0:
      *normal = -Vec3::UnitX();
      *centre = Vec3(kRoomHalf, 0, kRoomHeight / 2);
      break;
    case 1:
      *normal = Vec3::UnitX();
      *centre = Vec3(-kRoomHalf, 0, kRoomHeight / 2);
      break;
    case 2:
      *normal = -Vec3::UnitY();
      *centre = Vec3(0, kRoomHalf, kRoomHeight / 2);
      break;
    default:
      *normal = Vec3::UnitY();
      *centre = Vec3(0, -kRoomHalf, kRoomHeight / 2);
      break;
  }
  *right = up.cross(*normal);
}

Vec3 Round6(const Vec3& v) {
  return Vec3(std::round(v.x() * 1e6) / 1e6, std::round(v.y() * 1e6) / 1e6,
              std::round(v.z() * 1e6) / 1e6);
}

}  // namespace

// ---------------------------------------------------------------------------
// Public API
// ---------------------------------------------------------------------------

const char* SceneVariantName(SceneVariant variant) {
  switch (variant) {
    case SceneVariant::kDefault:
      return "default";
    case SceneVariant::kWhiteboard:
      return "whiteboard";
    case SceneVariant::kTableMoved:
      return "table_moved";
  }
  return "unknown";
}

Result<SceneVariant> ParseSceneVariant(const std::string& name) {
  if (name == "default") return SceneVariant::kDefault;
  if (name == "whiteboard") return SceneVariant::kWhiteboard;
  if (name == "table_moved") return SceneVariant::kTableMoved;
  return InvalidArgumentError(
      "scene variant must be one of default | whiteboard | table_moved, got '" + name + "'");
}

const char* SceneLightingName(SceneLighting lighting) {
  switch (lighting) {
    case SceneLighting::kFlat:
      return "flat";
    case SceneLighting::kDay:
      return "day";
    case SceneLighting::kEvening:
      return "evening";
    case SceneLighting::kLamp:
      return "lamp";
  }
  return "unknown";
}

Result<SceneLighting> ParseSceneLighting(const std::string& name) {
  if (name == "flat") return SceneLighting::kFlat;
  if (name == "day") return SceneLighting::kDay;
  if (name == "evening") return SceneLighting::kEvening;
  if (name == "lamp") return SceneLighting::kLamp;
  return InvalidArgumentError("lighting must be one of flat | day | evening | lamp, got '" + name +
                              "'");
}

void ApplySceneLighting(SceneLighting lighting, Scene* scene) {
  scene->lighting = lighting;
  scene->lights.clear();
  SceneLight L;
  switch (lighting) {
    case SceneLighting::kFlat:
      scene->ambient_rgb = {0.0, 0.0, 0.0};
      return;
    case SceneLighting::kDay:
      scene->ambient_rgb = {0.40, 0.42, 0.46};
      L.directional = true;
      L.direction_to_light = Vec3(0.45, -0.55, 0.70).normalized();
      L.color_rgb = {0.80, 0.77, 0.70};
      L.shadow_map_size = 2048;  // 5 mm texels over the room: the sun's penumbra
      L.shadow_softness_texels = 0.0;
      break;
    case SceneLighting::kEvening:
      scene->ambient_rgb = {0.075, 0.060, 0.048};
      L.directional = true;
      L.direction_to_light = Vec3(-0.75, 0.45, 0.35).normalized();
      L.color_rgb = {0.60, 0.36, 0.16};
      L.shadow_map_size = 2048;
      L.shadow_softness_texels = 0.0;
      break;
    case SceneLighting::kLamp:
      scene->ambient_rgb = {0.015, 0.014, 0.012};
      L.directional = false;
      L.position = Vec3(0.55, -0.65, 2.25);
      L.color_rgb = {2.6, 2.25, 1.75};
      L.shadow_map_size = 1024;
      L.shadow_softness_texels = 0.0;
      break;
  }
  scene->lights.push_back(L);
}

Aabb ArTableRoom() {
  Aabb b;
  b.min = Vec3(-kRoomHalf, -kRoomHalf, 0.0);
  b.max = Vec3(kRoomHalf, kRoomHalf, kRoomHeight);
  return b;
}

std::vector<SceneMarker> ArTableMarkers(SceneVariant variant) {
  std::vector<SceneMarker> out;
  const Vec3 shift = variant == SceneVariant::kTableMoved ? kTableMovedShift : Vec3::Zero();
  for (const MarkerSpec& s : MarkerSpecs()) {
    SceneMarker m;
    m.name = s.name;
    m.p_world = s.on_table ? Vec3(s.p + shift) : s.p;
    m.normal_world = s.normal;
    m.size_m = s.size;
    out.push_back(m);
  }
  return out;
}

Aabb SceneMesh::WorldBounds() const {
  Aabb b;
  b.min = Vec3::Constant(1e300);
  b.max = Vec3::Constant(-1e300);
  for (const Vec3& v : vertices) {
    const Vec3 w = T_world_mesh * v;
    b.min = b.min.cwiseMin(w);
    b.max = b.max.cwiseMax(w);
  }
  return b;
}

Scene BuildArTableScene(SceneVariant variant) {
  Scene scene;
  scene.name = std::string("ar_table_") + SceneVariantName(variant);
  const double R = kRoomHalf;
  const double H = kRoomHeight;

  // ---- Room ---------------------------------------------------------------
  {
    SceneMesh floor = MakeMesh("floor", FloorTexture());
    AddQuad(&floor, Vec3(0, 0, 0), Vec3::UnitX(), Vec3::UnitY(), R, R, 0, 0, 1, 1, 14, 14);
    floor.casts_shadows = false;
    scene.meshes.push_back(std::move(floor));
    SceneMesh ceiling = MakeMesh("ceiling", CeilingTexture());
    AddQuad(&ceiling, Vec3(0, 0, H), -Vec3::UnitX(), Vec3::UnitY(), R, R, 0, 0, 1, 1, 14, 14);
    ceiling.casts_shadows = false;
    scene.meshes.push_back(std::move(ceiling));
    for (int wall = 0; wall < 4; ++wall) {
      Vec3 c, n, right;
      WallFrame(wall, &c, &n, &right);
      SceneMesh m = MakeMesh("wall_" + std::to_string(wall), WallTexture(wall));
      AddQuad(&m, c, right, Vec3::UnitZ(), R, H / 2, 0, 0, 1, 1, 14, 6);
      m.casts_shadows = false;
      scene.meshes.push_back(std::move(m));
    }
  }

  // ---- Posters (2-3 per wall, 5 mm in front of it) -------------------------
  {
    const PosterSpec posters[] = {
        {0, -2.0, 1.55, 0.7, 1.0}, {0, 0.0, 1.7, 1.2, 0.8},   {0, 2.1, 1.4, 0.6, 0.85},
        {1, -1.9, 1.95, 0.9, 0.6}, {1, 0.85, 1.65, 0.6, 0.9}, {1, 2.3, 1.45, 0.8, 0.8},
        {2, -2.2, 1.6, 0.8, 1.1},  {2, 0.2, 1.55, 1.0, 0.7},  {2, 2.0, 1.5, 0.6, 0.9},
        {3, -2.0, 1.5, 1.0, 0.7},  {3, 0.0, 1.7, 0.7, 1.0},   {3, 2.2, 1.5, 0.9, 0.65},
    };
    int index = 0;
    for (const PosterSpec& ps : posters) {
      Vec3 c, n, right;
      WallFrame(ps.wall, &c, &n, &right);
      const Vec3 centre = Vec3(c.x(), c.y(), 0.0) + 0.005 * n + ps.s * right + Vec3(0, 0, ps.z);
      SceneMesh m = MakeMesh("poster_" + std::to_string(index), PosterTexture(index, ps.w, ps.h));
      AddQuad(&m, centre, right, Vec3::UnitZ(), ps.w / 2, ps.h / 2, 0, 0, 1, 1);
      m.casts_shadows = false;  // a print on the wall
      scene.meshes.push_back(std::move(m));
      ++index;
    }
  }

  // ---- Markers --------------------------------------------------------------
  const cv::Mat marker_tex = MarkerTexture();
  std::vector<SceneMesh> table_group;
  for (const MarkerSpec& s : MarkerSpecs()) {
    SceneMesh m = MakeMesh(s.name, marker_tex.clone());
    const Vec3 right = s.up.cross(s.normal);
    const double half = 0.75 * s.size;  // the checker is the middle 2/3 of the quad
    AddQuad(&m, s.p, right, s.up, half, half, 0, 0, 1, 1);
    m.casts_shadows = false;  // a print on a surface
    if (s.on_table)
      table_group.push_back(std::move(m));
    else
      scene.meshes.push_back(std::move(m));
  }

  // ---- Table and objects (world coordinates of the default placement) -------
  const Vec3 tc = TableCentre();
  {
    // Sides and underside of the top (wood atlas) + the printed top surface.
    SceneMesh top = MakeMesh("table_top", WoodTexture(768, 512, 1500.0, kSceneSeed + 30, 0.85));
    AddBox(&top, tc - Vec3(0, 0, kTableThickness / 2),
           Vec3(kTableHalfX, kTableHalfY, kTableThickness / 2), 0.0, top.texture_bgr.cols,
           top.texture_bgr.rows, 0.5, /*with_top=*/false);
    table_group.push_back(std::move(top));
    SceneMesh surface = MakeMesh("table_surface", TableSurfaceTexture());
    AddQuad(&surface, tc, Vec3::UnitX(), Vec3::UnitY(), kTableHalfX, kTableHalfY, 0, 0, 1, 1, 2, 4);
    table_group.push_back(std::move(surface));
    SceneMesh legs = MakeMesh("table_legs", LegTexture());
    const double leg_h = kTableTopZ - kTableThickness;
    for (int sx = -1; sx <= 1; sx += 2) {
      for (int sy = -1; sy <= 1; sy += 2) {
        const Vec3 lc(tc.x() + sx * (kTableHalfX - 0.06), tc.y() + sy * (kTableHalfY - 0.06),
                      leg_h / 2);
        AddBox(&legs, lc, Vec3(0.025, 0.025, leg_h / 2), 0.0, legs.texture_bgr.cols,
               legs.texture_bgr.rows);
      }
    }
    // A rail under the top, so the table reads as one piece of furniture.
    AddBox(&legs, Vec3(tc.x(), tc.y(), kTableTopZ - kTableThickness - 0.04),
           Vec3(0.012, kTableHalfY - 0.09, 0.04), 0.0, legs.texture_bgr.cols,
           legs.texture_bgr.rows);
    table_group.push_back(std::move(legs));
  }
  auto on_table = [&](double dx, double dy, double z_above = 0.0) {
    return Vec3(tc.x() + dx, tc.y() + dy, kTableTopZ + z_above);
  };
  {
    struct BoxSpec {
      const char* name;
      double dx, dy, hx, hy, hz, yaw, z_above;
    };
    const BoxSpec boxes[] = {
        {"box_cereal", -0.12, 0.42, 0.10, 0.035, 0.125, 0.35, 0.0},
        {"box_cube", 0.12, 0.28, 0.09, 0.09, 0.06, -0.26, 0.0},
        {"box_small", 0.18, -0.19, 0.05, 0.07, 0.03, 0.7, 0.0},
        {"tray", 0.02, 0.02, 0.13, 0.09, 0.01, 0.17, 0.0},
    };
    int index = 0;
    for (const BoxSpec& b : boxes) {
      SceneMesh m = MakeMesh(b.name, PackageTexture(index++));
      AddBox(&m, on_table(b.dx, b.dy, b.z_above + b.hz), Vec3(b.hx, b.hy, b.hz), b.yaw,
             m.texture_bgr.cols, m.texture_bgr.rows);
      table_group.push_back(std::move(m));
    }
    const BoxSpec books[] = {
        {"book_0", -0.10, -0.28, 0.085, 0.12, 0.015, 0.09, 0.0},
        {"book_1", -0.09, -0.27, 0.075, 0.105, 0.0125, -0.17, 0.03},
        {"book_2", 0.13, -0.50, 0.10, 0.13, 0.0175, 0.4, 0.0},
    };
    index = 0;
    for (const BoxSpec& b : books) {
      SceneMesh m = MakeMesh(b.name, BookTexture(index++));
      AddBox(&m, on_table(b.dx, b.dy, b.z_above + b.hz), Vec3(b.hx, b.hy, b.hz), b.yaw,
             m.texture_bgr.cols, m.texture_bgr.rows);
      table_group.push_back(std::move(m));
    }
    SceneMesh can = MakeMesh("can", CanTexture(0));
    AddCylinder(&can, on_table(-0.17, 0.14), 0.033, 0.12, 32, can.texture_bgr.cols,
                can.texture_bgr.rows);
    table_group.push_back(std::move(can));
    SceneMesh vase = MakeMesh("canister", CanTexture(1));
    AddCylinder(&vase, on_table(-0.16, -0.55), 0.06, 0.18, 40, vase.texture_bgr.cols,
                vase.texture_bgr.rows);
    table_group.push_back(std::move(vase));
    SceneMesh pyr = MakeMesh("pyramid", PyramidTexture());
    AddPyramid(&pyr, on_table(0.15, 0.56), 0.06, 0.10, 0.3);
    table_group.push_back(std::move(pyr));
  }
  const Vec3 shift = variant == SceneVariant::kTableMoved ? kTableMovedShift : Vec3::Zero();
  for (SceneMesh& m : table_group) {
    m.T_world_mesh = SE3d::Translation(shift);
    m.placed = true;
    scene.meshes.push_back(std::move(m));
  }

  // ---- Variant: whiteboard on the -x wall -----------------------------------
  if (variant == SceneVariant::kWhiteboard) {
    SceneMesh wb = MakeMesh("whiteboard", WhiteboardTexture());
    // A 2 cm thick board whose front face carries the whole drawing and whose
    // edges map to the frame strip of the texture. Placed where the cameras,
    // which mostly look down at the table, see a wall most often: its centre
    // is in view in 35 / 13 / 14 / 38 % of the frames of ar_table_01..04
    // (the best of the wall positions we measured).
    const double thick = 0.02;
    const Vec3 front_c(-R + thick, kWhiteboardCentreY, kWhiteboardCentreZ);
    AddQuad(&wb, front_c, Vec3::UnitY(), Vec3::UnitZ(), 0.75, 0.5, 0, 0, 1, 1, 3, 2);
    // Edges (top, bottom, sides) mapped to the frame strip of the texture.
    const double eu0 = 0.001, eu1 = 0.015;
    AddQuad(&wb, front_c + Vec3(-thick / 2, 0, 0.5), Vec3::UnitY(), Vec3::UnitX(), 0.75, thick / 2,
            eu0, eu0, eu1, eu1);
    AddQuad(&wb, front_c + Vec3(-thick / 2, 0, -0.5), Vec3::UnitY(), -Vec3::UnitX(), 0.75,
            thick / 2, eu0, eu0, eu1, eu1);
    AddQuad(&wb, front_c + Vec3(-thick / 2, 0.75, 0), Vec3::UnitX(), Vec3::UnitZ(), thick / 2, 0.5,
            eu0, eu0, eu1, eu1);
    AddQuad(&wb, front_c + Vec3(-thick / 2, -0.75, 0), -Vec3::UnitX(), Vec3::UnitZ(), thick / 2,
            0.5, eu0, eu0, eu1, eu1);
    scene.meshes.push_back(std::move(wb));
  }
  return scene;
}

Status WriteScene(const Scene& scene, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "meshes", ec);
  if (ec) return InternalError("scene: cannot create " + dir + "/meshes: " + ec.message());
  fs::create_directories(fs::path(dir) / "textures", ec);
  if (ec) return InternalError("scene: cannot create " + dir + "/textures: " + ec.message());

  std::ostringstream yaml;
  yaml << "# Written by nerfvins-sim (tools/sim/ar_table_scene.cc); see\n"
       << "# plugins/renderer_mesh/SCENE_FORMAT.md.\n";
  yaml << "format: nerfvins-mesh-scene\nversion: 1\nname: " << scene.name << "\n";
  yaml << "background_rgb: [" << scene.background_rgb[0] << ", " << scene.background_rgb[1] << ", "
       << scene.background_rgb[2] << "]\n";
  char buf[256];
  const bool lit = scene.lighting != SceneLighting::kFlat;
  if (!lit) {
    const Vec3 l = scene.direction_to_light.normalized();
    std::snprintf(buf, sizeof(buf),
                  "lighting:\n  ambient: %.4f\n  diffuse: %.4f\n  direction_to_light: [%.6f, "
                  "%.6f, %.6f]\n",
                  scene.ambient, scene.diffuse, l.x(), l.y(), l.z());
    yaml << buf;
  } else {
    yaml << "# lighting preset: " << SceneLightingName(scene.lighting) << "\n";
    std::snprintf(buf, sizeof(buf),
                  "lighting:\n  model: lights\n  ambient_rgb: [%.4f, %.4f, %.4f]\n",
                  scene.ambient_rgb[0], scene.ambient_rgb[1], scene.ambient_rgb[2]);
    yaml << buf << "  lights:\n";
    for (const SceneLight& L : scene.lights) {
      if (L.directional) {
        const Vec3 d = L.direction_to_light.normalized();
        std::snprintf(buf, sizeof(buf),
                      "    - type: directional\n      direction_to_light: [%.6f, %.6f, %.6f]\n",
                      d.x(), d.y(), d.z());
      } else {
        std::snprintf(buf, sizeof(buf), "    - type: point\n      position: [%.6f, %.6f, %.6f]\n",
                      L.position.x(), L.position.y(), L.position.z());
      }
      yaml << buf;
      std::snprintf(buf, sizeof(buf),
                    "      color_rgb: [%.4f, %.4f, %.4f]\n      shadows: true\n"
                    "      shadow_map_size: %d\n      shadow_softness_texels: %.2f\n",
                    L.color_rgb[0], L.color_rgb[1], L.color_rgb[2], L.shadow_map_size,
                    L.shadow_softness_texels);
      yaml << buf;
    }
  }
  yaml << "meshes:\n";

  for (const SceneMesh& m : scene.meshes) {
    if (m.vertices.size() != m.uvs.size())
      return InternalError("scene: mesh '" + m.name + "' has " + std::to_string(m.vertices.size()) +
                           " vertices but " + std::to_string(m.uvs.size()) + " uvs");
    if (m.texture_bgr.empty() || m.texture_bgr.type() != CV_8UC3)
      return InternalError("scene: mesh '" + m.name + "' has no 8-bit BGR texture");
    const std::string obj_rel = "meshes/" + m.name + ".obj";
    const std::string tex_rel = "textures/" + m.name + ".png";
    {
      std::ofstream obj(fs::path(dir) / obj_rel, std::ios::binary | std::ios::trunc);
      if (!obj) return InternalError("scene: cannot write " + dir + "/" + obj_rel);
      obj << "# " << m.name << ": " << m.vertices.size() << " vertices, " << m.faces.size()
          << " triangles\n";
      for (const Vec3& v : m.vertices) {
        const Vec3 r = Round6(v);
        std::snprintf(buf, sizeof(buf), "v %.6f %.6f %.6f\n", r.x(), r.y(), r.z());
        obj << buf;
      }
      for (const Vec2& t : m.uvs) {
        std::snprintf(buf, sizeof(buf), "vt %.6f %.6f\n", t.x(), t.y());
        obj << buf;
      }
      for (const auto& f : m.faces) {
        std::snprintf(buf, sizeof(buf), "f %d/%d %d/%d %d/%d\n", f[0] + 1, f[0] + 1, f[1] + 1,
                      f[1] + 1, f[2] + 1, f[2] + 1);
        obj << buf;
      }
      if (!obj) return InternalError("scene: write failed for " + dir + "/" + obj_rel);
    }
    try {
      const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 1};
      if (!cv::imwrite((fs::path(dir) / tex_rel).string(), m.texture_bgr, params))
        return InternalError("scene: cannot write " + dir + "/" + tex_rel);
    } catch (const cv::Exception& e) {
      return InternalError("scene: cannot write " + dir + "/" + tex_rel + ": " + e.what());
    }
    // No mesh of this world tiles its texture: clamp, so that filtering at
    // the texture's borders never blends in the opposite edge.
    yaml << "  - name: " << m.name << "\n    obj: " << obj_rel << "\n    texture: " << tex_rel
         << "\n    texture_wrap: clamp\n";
    if (lit && !m.casts_shadows) yaml << "    casts_shadows: false\n";
    if (m.placed) {
      const Quat q = m.T_world_mesh.q();
      const Vec3 p = Round6(m.T_world_mesh.p());
      std::snprintf(buf, sizeof(buf),
                    "    T_world_mesh: {q_xyzw: [%.9f, %.9f, %.9f, %.9f], p: [%.6f, %.6f, %.6f]}\n",
                    q.x(), q.y(), q.z(), q.w(), p.x() + 0.0, p.y() + 0.0, p.z() + 0.0);
      yaml << buf;
    }
  }
  std::ofstream out(fs::path(dir) / "scene.yaml", std::ios::binary | std::ios::trunc);
  if (!out) return InternalError("scene: cannot write " + dir + "/scene.yaml");
  out << yaml.str();
  if (!out) return InternalError("scene: write failed for " + dir + "/scene.yaml");
  return Status::Ok();
}

Status WriteArTableScene(const std::string& dir, SceneVariant variant, SceneLighting lighting) {
  try {
    Scene scene = BuildArTableScene(variant);
    ApplySceneLighting(lighting, &scene);
    return WriteScene(scene, dir);
  } catch (const cv::Exception& e) {
    return InternalError(std::string("scene: OpenCV error while building the scene: ") + e.what());
  } catch (const std::exception& e) {
    return InternalError(std::string("scene: error while building the scene: ") + e.what());
  }
}

Result<Vec3> OrbitCentreFromTrajectories(const std::vector<std::vector<StampedPose>>& trajectories,
                                         const SE3d& T_imu_cam) {
  Mat3 A = Mat3::Zero();
  Vec3 b = Vec3::Zero();
  size_t n = 0;
  for (const auto& traj : trajectories) {
    for (const StampedPose& p : traj) {
      const SE3d T_world_cam = p.T_world_body * T_imu_cam;
      const Vec3 d = T_world_cam.R().col(2);
      const Mat3 P = Mat3::Identity() - d * d.transpose();
      A += P;
      b += P * T_world_cam.p();
      ++n;
    }
  }
  if (n < 2) return InvalidArgumentError("orbit centre: needs at least 2 poses");
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(A);
  if (eig.eigenvalues()(0) < 1e-9 * std::max(1.0, eig.eigenvalues()(2)))
    return FailedPreconditionError("orbit centre: the optical axes are (nearly) parallel");
  return Vec3(A.ldlt().solve(b));
}

}  // namespace nerfvins::sim
