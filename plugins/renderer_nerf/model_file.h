// The model file <map_dir>/model.nvnerf, format version 1.
//
// Little-endian binary:
//   offset  size  field
//   0       8     magic "NVNERF\r\n"
//   8       4     u32 format version (1)
//   12      4     u32 header size in bytes (32)
//   16      8     u64 payload size in bytes
//   24      4     u32 CRC-32 (IEEE 802.3, reflected, poly 0xEDB88320) of the payload
//   28      4     u32 reserved (0)
//   32      ...   payload:
//     u32 n, n bytes   YAML of the architecture (model + march options, nerf_options.h)
//     17 x f64         scene space (SceneSpace::Serialize)
//     u32 R            occupancy resolution
//     u64 words, words x u64   occupancy bitfield (cell x + R (y + R z) -> bit)
//     u64 R^3, R^3 x u8        cell density estimates, q = round(16 log2(1 + sigma))
//     u64 n, n x f32   hash-table parameters (HashGrid layout)
//     u64 n, n x f32   MLP parameters (density then colour network)
//
// Loading checks, in order: the file opens, the magic, the version, that the
// file holds header + payload bytes (truncation), the CRC, then the contents
// against the architecture in the header. Each failure is a DATA_LOSS /
// FAILED_PRECONDITION error naming the file and what was wrong.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_nerf/nerf_model.h"

namespace nerfvins::nerf {

constexpr uint32_t kModelFormatVersion = 1;
constexpr const char* kModelFileName = "model.nvnerf";

/// 8-bit log quantization of a density (1/model unit): q = round(16 log2(1 + sigma)),
/// sigma up to ~6e4; relative error <= 2.2 %.
uint8_t QuantizeDensity(float sigma);
float DequantizeDensity(uint8_t q);

/// CRC-32 (IEEE) of a byte range, continuing from `crc` (0 to start).
uint32_t Crc32(const void* data, size_t size, uint32_t crc = 0);

Status SaveField(const NerfField& field, const std::string& path);
Result<NerfField> LoadField(const std::string& path);

}  // namespace nerfvins::nerf
