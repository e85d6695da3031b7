#include "plugins/renderer_nerf/model_file.h"

#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

namespace nerfvins::nerf {

namespace {

constexpr char kMagic[8] = {'N', 'V', 'N', 'E', 'R', 'F', '\r', '\n'};
constexpr uint32_t kHeaderSize = 32;

// Little-endian writer/reader over a byte buffer (independent of the host's
// byte order).
class Writer {
 public:
  void U32(uint32_t v) {
    for (int i = 0; i < 4; ++i) buf_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void U64(uint64_t v) {
    for (int i = 0; i < 8; ++i) buf_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void F64(double v) {
    uint64_t u;
    std::memcpy(&u, &v, 8);
    U64(u);
  }
  void F32(float v) {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    U32(u);
  }
  void Bytes(const std::string& s) { buf_.insert(buf_.end(), s.begin(), s.end()); }
  std::vector<uint8_t>& buffer() { return buf_; }

 private:
  std::vector<uint8_t> buf_;
};

class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : p_(data), end_(data + size) {}
  bool U32(uint32_t* v) {
    if (end_ - p_ < 4) return false;
    *v = 0;
    for (int i = 0; i < 4; ++i) *v |= static_cast<uint32_t>(p_[i]) << (8 * i);
    p_ += 4;
    return true;
  }
  bool U64(uint64_t* v) {
    if (end_ - p_ < 8) return false;
    *v = 0;
    for (int i = 0; i < 8; ++i) *v |= static_cast<uint64_t>(p_[i]) << (8 * i);
    p_ += 8;
    return true;
  }
  bool F64(double* v) {
    uint64_t u;
    if (!U64(&u)) return false;
    std::memcpy(v, &u, 8);
    return true;
  }
  bool F32(float* v) {
    uint32_t u;
    if (!U32(&u)) return false;
    std::memcpy(v, &u, 4);
    return true;
  }
  bool Bytes(size_t n, std::string* s) {
    if (static_cast<size_t>(end_ - p_) < n) return false;
    s->assign(reinterpret_cast<const char*>(p_), n);
    p_ += n;
    return true;
  }
  size_t remaining() const { return static_cast<size_t>(end_ - p_); }

 private:
  const uint8_t* p_;
  const uint8_t* end_;
};

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? (0xEDB88320u ^ (c >> 1)) : (c >> 1);
      t[i] = c;
    }
    return t;
  }();
  return table;
}

}  // namespace

uint8_t QuantizeDensity(float sigma) {
  if (!(sigma > 0.0f)) return 0;
  const double q = std::round(16.0 * std::log2(1.0 + sigma));
  return static_cast<uint8_t>(q > 255.0 ? 255.0 : q);
}

float DequantizeDensity(uint8_t q) { return static_cast<float>(std::exp2(q / 16.0) - 1.0); }

uint32_t Crc32(const void* data, size_t size, uint32_t crc) {
  const auto& t = CrcTable();
  const uint8_t* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  for (size_t i = 0; i < size; ++i) crc = t[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

Status SaveField(const NerfField& field, const std::string& path) {
  Writer payload;
  const std::string yaml = ModelOptionsToYaml(field.model.options(), field.march);
  payload.U32(static_cast<uint32_t>(yaml.size()));
  payload.Bytes(yaml);
  for (double v : field.space.Serialize()) payload.F64(v);
  payload.U32(static_cast<uint32_t>(field.occupancy.resolution()));
  const auto& bits = field.occupancy.bits();
  payload.U64(bits.size());
  for (uint64_t w : bits) payload.U64(w);
  // Per-cell density estimates, quantized q = round(16 log2(1 + sigma)) (8 bits),
  // so a renderer can re-threshold the grid (render.occupancy_threshold).
  const auto& dens = field.occupancy.density();
  payload.U64(dens.size());
  {
    std::string q(dens.size(), '\0');
    for (size_t i = 0; i < dens.size(); ++i) q[i] = static_cast<char>(QuantizeDensity(dens[i]));
    payload.Bytes(q);
  }
  const auto& table = field.model.grid().params();
  payload.U64(table.size());
  for (float v : table) payload.F32(v);
  const auto& mlp = field.model.mlp_params();
  payload.U64(mlp.size());
  for (float v : mlp) payload.F32(v);

  const std::vector<uint8_t>& body = payload.buffer();
  Writer header;
  header.Bytes(std::string(kMagic, 8));
  header.U32(kModelFormatVersion);
  header.U32(kHeaderSize);
  header.U64(body.size());
  header.U32(Crc32(body.data(), body.size()));
  header.U32(0);

  // Write to a temporary name, then rename: a crash never leaves a half file.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return InternalError("cannot create '" + tmp + "'");
    out.write(reinterpret_cast<const char*>(header.buffer().data()), header.buffer().size());
    out.write(reinterpret_cast<const char*>(body.data()), body.size());
    out.flush();
    if (!out) return InternalError("error writing '" + tmp + "' (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return InternalError("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
  return Status::Ok();
}

Result<NerfField> LoadField(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(path + ": cannot open the model file");
  std::vector<uint8_t> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (data.size() < 8 || std::memcmp(data.data(), kMagic, 8) != 0)
    return DataLossError(path +
                         ": not a NeRF-VINS nerf model (bad magic; expected \"NVNERF\\r\\n\")");
  Reader hr(data.data() + 8, data.size() - 8);
  uint32_t version = 0, header_size = 0, crc = 0, reserved = 0;
  uint64_t payload_size = 0;
  if (!hr.U32(&version)) return DataLossError(path + ": truncated header");
  if (version != kModelFormatVersion)
    return FailedPreconditionError(path + ": model format version " + std::to_string(version) +
                                   ", this plugin reads version " +
                                   std::to_string(kModelFormatVersion) +
                                   " (retrain the map or use a matching plugin)");
  if (!hr.U32(&header_size) || !hr.U64(&payload_size) || !hr.U32(&crc) || !hr.U32(&reserved))
    return DataLossError(path + ": truncated header (" + std::to_string(data.size()) + " bytes)");
  if (header_size != kHeaderSize)
    return DataLossError(path + ": header size " + std::to_string(header_size) + ", expected " +
                         std::to_string(kHeaderSize));
  if (data.size() < kHeaderSize + payload_size)
    return DataLossError(path + ": truncated: the header announces " +
                         std::to_string(payload_size) + " payload bytes, the file holds " +
                         std::to_string(data.size() - kHeaderSize));
  if (data.size() > kHeaderSize + payload_size)
    return DataLossError(path + ": " + std::to_string(data.size() - kHeaderSize - payload_size) +
                         " unexpected bytes after the payload");
  const uint8_t* body = data.data() + kHeaderSize;
  const uint32_t actual = Crc32(body, payload_size);
  if (actual != crc) {
    char msg[128];
    std::snprintf(msg, sizeof(msg),
                  ": checksum mismatch (stored CRC-32 %08x, computed %08x): the file is corrupt",
                  crc, actual);
    return DataLossError(path + msg);
  }

  Reader r(body, payload_size);
  auto corrupt = [&](const std::string& what) { return DataLossError(path + ": " + what); };
  uint32_t yaml_size = 0;
  std::string yaml;
  if (!r.U32(&yaml_size) || !r.Bytes(yaml_size, &yaml))
    return corrupt("payload ends inside the architecture YAML");
  NerfField field;
  ModelOptions model_options;
  Status st = ParseModelOptionsYaml(yaml, &model_options, &field.march);
  if (!st.ok()) return corrupt("bad architecture in the header: " + st.message());
  std::array<double, 17> sp{};
  for (double& v : sp)
    if (!r.F64(&v)) return corrupt("payload ends inside the scene space");
  auto space = SceneSpace::Deserialize(sp);
  if (!space.ok()) return corrupt(space.status().message());
  field.space = *space;
  uint32_t res = 0;
  uint64_t words = 0;
  if (!r.U32(&res) || !r.U64(&words)) return corrupt("payload ends inside the occupancy grid");
  if (res < 8 || res > 1024 || res % 8 != 0)
    return corrupt("occupancy resolution " + std::to_string(res) + " invalid");
  field.occupancy = OccupancyGrid(static_cast<int>(res));
  if (words != field.occupancy.bits().size())
    return corrupt("occupancy grid has " + std::to_string(words) + " words, expected " +
                   std::to_string(field.occupancy.bits().size()));
  std::vector<uint64_t> bits(words);
  for (uint64_t& w : bits)
    if (!r.U64(&w)) return corrupt("payload ends inside the occupancy grid");
  uint64_t cells = 0;
  std::string q;
  if (!r.U64(&cells) || cells != static_cast<uint64_t>(field.occupancy.num_cells()) ||
      !r.Bytes(cells, &q))
    return corrupt("payload ends inside the occupancy densities");
  for (size_t i = 0; i < q.size(); ++i)
    field.occupancy.density()[i] = DequantizeDensity(static_cast<uint8_t>(q[i]));
  field.occupancy.SetBits(bits);

  auto model = NerfModel::Create(model_options);
  if (!model.ok()) return corrupt("bad architecture: " + model.status().message());
  field.model = std::move(*model);
  uint64_t n = 0;
  if (!r.U64(&n)) return corrupt("payload ends before the hash tables");
  if (n != field.model.grid().params().size())
    return corrupt("hash tables hold " + std::to_string(n) + " values, the architecture needs " +
                   std::to_string(field.model.grid().params().size()));
  for (float& v : field.model.grid().params())
    if (!r.F32(&v)) return corrupt("payload ends inside the hash tables");
  if (!r.U64(&n)) return corrupt("payload ends before the MLP weights");
  if (n != field.model.mlp_params().size())
    return corrupt("MLP weights hold " + std::to_string(n) + " values, the architecture needs " +
                   std::to_string(field.model.mlp_params().size()));
  for (float& v : field.model.mlp_params())
    if (!r.F32(&v)) return corrupt("payload ends inside the MLP weights");
  if (r.remaining() != 0)
    return corrupt(std::to_string(r.remaining()) + " unexpected bytes at the end of the payload");
  for (float v : field.model.grid().params())
    if (!std::isfinite(v)) return corrupt("the hash tables hold non-finite values");
  for (float v : field.model.mlp_params())
    if (!std::isfinite(v)) return corrupt("the MLP weights hold non-finite values");
  field.model.grid().MakeHalfTables();  // rendering reads half-precision tables where the CPU can
  return field;
}

}  // namespace nerfvins::nerf
