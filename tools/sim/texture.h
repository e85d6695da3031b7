// Procedural, seeded texture painting for the simulator's scene.
//
// Everything here is deterministic: a TexturePainter owns a GaussianRng seeded
// by the caller, and only uses OpenCV operations whose results do not depend
// on the number of threads (drawing, cubic resize, Gaussian blur, arithmetic).
//
// The painter works in texels; callers give sizes in metres through
// `texels_per_m` so that feature sizes are physical (e.g. the finest noise on
// a wall is 1.5 cm, which is ~1 px at the 3 m the walls are seen from at
// 424 x 240). Patterns are never exactly periodic: shapes, text, checker
// patches and Voronoi tiles are placed at random, so a tracker cannot alias.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "tools/sim/random.h"

namespace nerfvins::sim {

class TexturePainter {
 public:
  /// A width x height BGR canvas (CV_8UC3) of `texels_per_m` texels per metre.
  TexturePainter(int width, int height, double texels_per_m, uint64_t seed);

  cv::Mat& image() { return img_; }
  const cv::Mat& image() const { return img_; }
  int width() const { return img_.cols; }
  int height() const { return img_.rows; }
  double texels_per_m() const { return tpm_; }
  /// Metres to texels (at least 1).
  int Px(double metres) const;

  double Uniform(double lo, double hi) { return lo + (hi - lo) * rng_.Uniform(); }
  int UniformInt(int lo, int hi_inclusive);
  /// A colour with hue in [0, 180) (OpenCV HSV), saturation and value ranges in [0, 255].
  cv::Scalar RandomColor(double sat_lo = 80, double sat_hi = 255, double val_lo = 60,
                         double val_hi = 255);

  /// Multi-octave value noise (CV_32F, zero mean, ~[-1, 1]: divided by 2.5
  /// std): `octaves` octaves of bicubically upsampled random grids with cells
  /// of finest_m, 2.2 finest_m, 2.2^2 finest_m, ...; each octave's amplitude is
  /// `persistence` times that of the next coarser one. aspect > 1 stretches
  /// the cells along x (wood grain).
  cv::Mat FractalNoise(double finest_m, int octaves, double persistence, double aspect = 1.0);

  /// Fills the canvas with noise mapped through a colour ramp c0 -> c1 -> c2.
  void FillNoise(const cv::Scalar& c0, const cv::Scalar& c1, const cv::Scalar& c2, double finest_m,
                 int octaves, double persistence, double aspect = 1.0);
  /// Multiplies the canvas by (1 + amount * noise): breaks up uniform areas.
  void ModulateNoise(double amount, double finest_m, int octaves, double persistence = 0.6);
  /// Linear colour gradient over a rectangle (texels).
  void Gradient(const cv::Rect& rect, const cv::Scalar& a, const cv::Scalar& b, double angle_rad);
  /// Irregular "stone tile" floor: Voronoi cells of jittered points spaced
  /// ~cell_m, each with its own colour from the ramp, separated by grout.
  void VoronoiTiles(double cell_m, const cv::Scalar& c0, const cv::Scalar& c1,
                    const cv::Scalar& grout, double grout_m);
  /// `count` random filled/outlined shapes (circles, ellipses, rotated
  /// rectangles, triangles, stars, polylines) of size [min_m, max_m].
  void Shapes(int count, double min_m, double max_m, const cv::Rect& area = cv::Rect());
  /// `count` random words / numbers, text height in [min_m, max_m].
  void Text(int count, double min_m, double max_m, const cv::Rect& area = cv::Rect(),
            const cv::Scalar* color = nullptr);
  /// One line of text with the baseline-left corner at (x, y) texels.
  void TextAt(const std::string& text, cv::Point org, double height_m, const cv::Scalar& color,
              int font, double thickness_rel = 0.1);
  /// `count` small checker patches (3-6 cells a side, random cell size in
  /// [min_cell_m, max_cell_m], random rotation and colours).
  void CheckerPatches(int count, double min_cell_m, double max_cell_m,
                      const cv::Rect& area = cv::Rect());
  /// A barcode-like block of random bar widths.
  void Barcode(const cv::Rect& rect);
  /// Random paper sheets (light rectangles with lines of text).
  void Papers(int count, double min_m, double max_m, const cv::Rect& area = cv::Rect());
  /// Border frame of `width_m`.
  void Frame(double width_m, const cv::Scalar& color);
  /// A copy of the canvas.
  cv::Mat Result() const { return img_.clone(); }

  /// A random word from a fixed vocabulary.
  std::string RandomWord();

 private:
  cv::Rect AreaOrAll(const cv::Rect& area) const;
  cv::Point RandomPoint(const cv::Rect& area);

  cv::Mat img_;
  double tpm_;
  GaussianRng rng_;
};

}  // namespace nerfvins::sim
