#include "plugins/renderer_mesh/obj_loader.h"

#include <gtest/gtest.h>

namespace nerfvins::mesh {
namespace {

TEST(ObjLoader, ParsesCornerFormatsNegativeIndicesAndPolygons) {
  const std::string text =
      "# a comment\n"
      "o thing\ng group\ns off\nusemtl m\nmtllib x.mtl\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\n"
      "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
      "vn 0 0 1\n"
      "f 1/1 2/2 3/3\n"
      "f -4/-4/1 -2/-2/1 -1/-1/1   # negative = relative\n"
      "f 1 2 3 4\n"           // quad without texcoords -> 2 triangles
      "f 1//1 2//1 3//1\r\n"  // v//vn, CRLF
      "v +2.5e-1 -1E2 3\n";
  Result<ObjMesh> m = ParseObj(text, "t.obj");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ASSERT_EQ(m->positions.size(), 5u);
  EXPECT_DOUBLE_EQ(m->positions[4].x(), 0.25);
  EXPECT_DOUBLE_EQ(m->positions[4].y(), -100.0);
  ASSERT_EQ(m->texcoords.size(), 4u);
  ASSERT_EQ(m->triangles.size(), 5u);
  EXPECT_EQ(m->triangles[0].v[2], 2);
  EXPECT_EQ(m->triangles[0].vt[1], 1);
  EXPECT_EQ(m->triangles[1].v[0], 0);  // -4 of 4 vertices
  EXPECT_EQ(m->triangles[1].v[2], 3);
  EXPECT_EQ(m->triangles[1].vt[2], 3);
  // Fan of the quad: (0,1,2), (0,2,3).
  EXPECT_EQ(m->triangles[2].v[0], 0);
  EXPECT_EQ(m->triangles[3].v[1], 2);
  EXPECT_EQ(m->triangles[3].v[2], 3);
  EXPECT_EQ(m->triangles[3].vt[0], -1);
  EXPECT_EQ(m->triangles[4].vt[0], -1);
}

TEST(ObjLoader, ErrorsNameFileAndLine) {
  struct Case {
    std::string text, expect;
  } cases[] = {
      {"v 0 0 0\nv 1 0 0\nf 1 2 3\n", "t.obj:3: vertex index 3 out of range"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/4 2 3\n", "t.obj:4: texture index 4 out of range"},
      {"v 0 0 zero\n", "t.obj:1: bad vertex coordinate 'zero'"},
      {"v 0 0\n", "t.obj:1: 'v' needs 3 coordinates"},
      {"v 0 0 0\n\nl 1 2\n", "t.obj:3: unsupported OBJ statement 'l'"},
      {"v 0 0 0\nf 1 1\n", "t.obj:2: a face needs at least 3 corners"},
      {"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 0 1 2\n", "t.obj:4: vertex index 0 out of range"},
      {"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1/1/1/1 2 3\n", "t.obj:4: bad face corner"},
      {"v 0 0 nan\n", "t.obj:1: bad vertex coordinate 'nan'"},
  };
  for (const auto& c : cases) {
    Result<ObjMesh> m = ParseObj(c.text, "t.obj");
    ASSERT_FALSE(m.ok()) << c.text;
    EXPECT_EQ(m.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(m.status().message().find(c.expect), std::string::npos)
        << "got: " << m.status().message() << "\nexpected: " << c.expect;
  }
}

TEST(ObjLoader, MissingFileIsNotFound) {
  Result<ObjMesh> m = LoadObj("/nonexistent/x.obj");
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), StatusCode::kNotFound);
  EXPECT_NE(m.status().message().find("/nonexistent/x.obj"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::mesh
