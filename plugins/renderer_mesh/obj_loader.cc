#include "plugins/renderer_mesh/obj_loader.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

namespace nerfvins::mesh {

namespace {

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

/// Splits a line into whitespace-separated tokens.
void Tokenize(std::string_view line, std::vector<std::string_view>* tokens) {
  tokens->clear();
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    size_t j = i;
    while (j < line.size() && !IsSpace(line[j])) ++j;
    if (j > i) tokens->push_back(line.substr(i, j - i));
    i = j;
  }
}

bool ParseDouble(std::string_view s, double* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(*out);
}

bool ParseInt(std::string_view s, long* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

/// Resolves an OBJ index (1-based, or negative = relative to the end).
bool ResolveIndex(long idx, size_t count, int* out) {
  long r = 0;
  if (idx > 0) {
    r = idx - 1;
  } else if (idx < 0) {
    r = static_cast<long>(count) + idx;
  } else {
    return false;
  }
  if (r < 0 || r >= static_cast<long>(count)) return false;
  *out = static_cast<int>(r);
  return true;
}

}  // namespace

Result<ObjMesh> ParseObj(std::string_view text, const std::string& name) {
  ObjMesh mesh;
  std::vector<std::string_view> tok;
  std::vector<int> corner_v, corner_vt;
  size_t line_no = 0;
  size_t pos = 0;
  while (pos <= text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (const size_t hash = line.find('#'); hash != std::string_view::npos)
      line = line.substr(0, hash);
    Tokenize(line, &tok);
    if (tok.empty()) {
      if (end == text.size()) break;
      continue;
    }
    auto err = [&](const std::string& what) {
      return InvalidArgumentError(name + ":" + std::to_string(line_no) + ": " + what);
    };
    const std::string_view kw = tok[0];
    if (kw == "v") {
      if (tok.size() < 4 || tok.size() > 5) return err("'v' needs 3 coordinates (x y z)");
      Vec3 p;
      for (int i = 0; i < 3; ++i)
        if (!ParseDouble(tok[1 + i], &p[i]))
          return err("bad vertex coordinate '" + std::string(tok[1 + i]) + "'");
      mesh.positions.push_back(p);
    } else if (kw == "vt") {
      if (tok.size() < 3 || tok.size() > 4) return err("'vt' needs 2 coordinates (u v)");
      Vec2 t;
      for (int i = 0; i < 2; ++i)
        if (!ParseDouble(tok[1 + i], &t[i]))
          return err("bad texture coordinate '" + std::string(tok[1 + i]) + "'");
      mesh.texcoords.push_back(t);
    } else if (kw == "f") {
      if (tok.size() < 4) return err("a face needs at least 3 corners");
      corner_v.clear();
      corner_vt.clear();
      for (size_t i = 1; i < tok.size(); ++i) {
        const std::string_view c = tok[i];
        const size_t s1 = c.find('/');
        const std::string_view sv = c.substr(0, s1);
        std::string_view svt;
        if (s1 != std::string_view::npos) {
          const size_t s2 = c.find('/', s1 + 1);
          svt =
              c.substr(s1 + 1, s2 == std::string_view::npos ? std::string_view::npos : s2 - s1 - 1);
          if (s2 != std::string_view::npos && c.find('/', s2 + 1) != std::string_view::npos)
            return err("bad face corner '" + std::string(c) + "'");
        }
        long iv = 0;
        int v = 0;
        if (!ParseInt(sv, &iv))
          return err("bad vertex index in face corner '" + std::string(c) + "'");
        if (!ResolveIndex(iv, mesh.positions.size(), &v))
          return err("vertex index " + std::to_string(iv) + " out of range (" +
                     std::to_string(mesh.positions.size()) + " vertices so far)");
        int vt = -1;
        if (!svt.empty()) {
          long it = 0;
          if (!ParseInt(svt, &it))
            return err("bad texture index in face corner '" + std::string(c) + "'");
          if (!ResolveIndex(it, mesh.texcoords.size(), &vt))
            return err("texture index " + std::to_string(it) + " out of range (" +
                       std::to_string(mesh.texcoords.size()) + " texture coordinates so far)");
        }
        corner_v.push_back(v);
        corner_vt.push_back(vt);
      }
      for (size_t k = 1; k + 1 < corner_v.size(); ++k) {
        ObjMesh::Triangle t;
        const size_t idx[3] = {0, k, k + 1};
        for (int j = 0; j < 3; ++j) {
          t.v[j] = corner_v[idx[j]];
          t.vt[j] = corner_vt[idx[j]];
        }
        mesh.triangles.push_back(t);
      }
    } else if (kw == "vn" || kw == "o" || kw == "g" || kw == "s" || kw == "usemtl" ||
               kw == "mtllib") {
      // ignored (see the header)
    } else {
      return err("unsupported OBJ statement '" + std::string(kw) +
                 "' (supported: v, vt, vn, f, o, g, s, usemtl, mtllib)");
    }
    if (end == text.size()) break;
  }
  return mesh;
}

Result<ObjMesh> LoadObj(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return NotFoundError("cannot open OBJ file '" + path + "'");
  std::ostringstream ss;
  ss << f.rdbuf();
  if (f.bad()) return DataLossError("error reading OBJ file '" + path + "'");
  return ParseObj(ss.str(), path);
}

}  // namespace nerfvins::mesh
