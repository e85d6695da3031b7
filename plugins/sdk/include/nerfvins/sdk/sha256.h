// SHA-256 (FIPS 180-4) of byte strings and files, as lowercase hex. Used for
// the model checksum in map.yaml (docs/MAP_FORMAT.md: model_sha256).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "nerfvins/sdk/status.h"

namespace nerfvins {

/// Incremental SHA-256.
class Sha256 {
 public:
  Sha256();
  void Update(const void* data, size_t size);
  /// The digest as 64 lowercase hex characters. The object must not be
  /// updated afterwards.
  std::string HexDigest();

 private:
  void Block(const uint8_t* block);
  uint32_t h_[8];
  uint8_t buffer_[64];
  size_t buffered_ = 0;
  uint64_t total_bytes_ = 0;
};

/// SHA-256 of a string's bytes.
std::string Sha256Hex(const std::string& bytes);

/// SHA-256 of a file's contents (read in chunks). NOT_FOUND / DATA_LOSS name
/// the file.
Result<std::string> Sha256File(const std::string& path);

}  // namespace nerfvins
