// A small Wavefront OBJ reader for the subset of SCENE_FORMAT.md:
//   v x y z [w]        positions (w ignored)
//   vt u v [w]         texture coordinates (OBJ: v up; w ignored)
//   vn ...             ignored (normals come from the triangle geometry)
//   f a b c ...        corners as v, v/vt, v//vn or v/vt/vn; 1-based or
//                      negative (relative) indices; polygons with > 3 corners
//                      are fan-triangulated (convex polygons)
//   o g s usemtl mtllib  ignored (grouping / materials)
// Anything else (l, p, curv, ...) is an error naming file:line.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::mesh {

struct ObjMesh {
  struct Triangle {
    int v[3];   ///< indices into positions
    int vt[3];  ///< indices into texcoords, -1 where the corner has none
  };
  std::vector<Vec3> positions;
  std::vector<Vec2> texcoords;
  std::vector<Triangle> triangles;
};

/// Parses OBJ text; errors read "<name>:<line>: <what>".
Result<ObjMesh> ParseObj(std::string_view text, const std::string& name);
/// Reads and parses an OBJ file.
Result<ObjMesh> LoadObj(const std::string& path);

}  // namespace nerfvins::mesh
