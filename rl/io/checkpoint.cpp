#include "rl/io/checkpoint.hpp"

#include <fmt/format.h>
#include <xxhash.h>

#include <cstring>
#include <stdexcept>

namespace qmp::rl::io {

namespace {

// "QMPCKPT" followed by the version digit, read as a little-endian uint64.
constexpr uint64_t kMagicStem = 0x0054504b43504d51ull;
constexpr uint64_t magic_of(int version) { return kMagicStem | (uint64_t('0' + version) << 56); }

struct Envelope {
  uint64_t magic, payload_bytes, checksum;
};

}  // namespace

std::string seal_checkpoint(const std::string& payload) {
  const Envelope e{magic_of(kCheckpointVersion), payload.size(), XXH3_64bits(payload.data(), payload.size())};
  std::string out(sizeof e, '\0');
  std::memcpy(out.data(), &e, sizeof e);
  out += payload;
  return out;
}

CheckpointPayload open_checkpoint(const std::string& bytes, const std::string& path) {
  uint64_t magic = 0;
  if (bytes.size() >= sizeof magic) std::memcpy(&magic, bytes.data(), sizeof magic);
  if ((magic & 0x00ffffffffffffffull) != kMagicStem) throw std::runtime_error(path + ": not a qmp checkpoint");
  const int version = int(magic >> 56) - '0';
  CheckpointPayload out;
  out.version = version;
  if (version == 1 || version == 2) {
    out.payload = bytes.substr(sizeof magic);
    return out;
  }
  if (version != kCheckpointVersion)
    throw std::runtime_error(fmt::format("{}: checkpoint format version {}, this qmp reads versions 1 to {}", path,
                                         char(magic >> 56), kCheckpointVersion));
  Envelope e{};
  if (bytes.size() < sizeof e) throw std::runtime_error(path + ": checkpoint cut short (no complete header)");
  std::memcpy(&e, bytes.data(), sizeof e);
  if (e.payload_bytes != bytes.size() - sizeof e)
    throw std::runtime_error(fmt::format("{}: checkpoint is {} bytes, its header says {}; the file was cut or extended",
                                         path, bytes.size(), e.payload_bytes + sizeof e));
  if (XXH3_64bits(bytes.data() + sizeof e, e.payload_bytes) != e.checksum)
    throw std::runtime_error(path + ": checkpoint checksum mismatch; the file is damaged");
  out.payload = bytes.substr(sizeof e);
  return out;
}

}  // namespace qmp::rl::io
