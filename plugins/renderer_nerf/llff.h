// Conversion of an LLFF capture (Mildenhall et al. 2019, "Local Light Field
// Fusion") into a map folder (transforms.json + images), to check the
// radiance field on real photographs.
//
// poses_bounds.npy: N x 17 float64 (NumPy .npy, C order). Row i is a 3x5
// matrix, row-major, [R | t | (h, w, f)] with the columns of R the camera's
// axes in the world in the order [down, right, back], followed by the near and
// far depth bounds of image i. (h, w, f) are for the full-resolution images;
// f is scaled to the converted images. OpenCV camera axes are
//     x = right = R[:,1],  y = down = R[:,0],  z = forward = -back = -R[:,2].
// The principal point is the image centre (LLFF convention, pixel corners at
// integers), i.e. cx = w/2 - 0.5 in our pixel-centre convention.
#pragma once

#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins::nerf {

struct LlffPose {
  double R[3][3];  ///< as stored: columns down, right, back
  double t[3];
  double h = 0, w = 0, f = 0;
  double near = 0, far = 0;
};

/// Reads poses_bounds.npy (errors name the file and what is wrong).
Result<std::vector<LlffPose>> ReadLlffPoses(const std::string& npy_path);

struct LlffConvertOptions {
  std::string input_dir;  ///< holds poses_bounds.npy and image_subdir/
  std::string image_subdir = "images_16";
  std::string output_dir;  ///< the map folder to write
};

struct LlffConvertResult {
  int frames = 0;
  int width = 0, height = 0;
  double near_min = 0, far_max = 0;  ///< depth bounds over all images (map units)
};

/// Writes output_dir/transforms.json and output_dir/images/*.png (copies, sorted by name).
Result<LlffConvertResult> ConvertLlff(const LlffConvertOptions& options);

}  // namespace nerfvins::nerf
