#include "rl/io/checkpoint.hpp"

#include <fmt/format.h>
#include <xxhash.h>

#include <cctype>
#include <cstring>
#include <stdexcept>

namespace qmp::rl::io {

namespace {

// Versions 1 and 2 began "QMPCKPT1" / "QMPCKPT2". Later ones begin "QMPCKv" and two version
// digits: several bits from the legacy magics, so no single flipped bit turns a checksummed
// file into a legacy one, which would be read unverified.
constexpr char kLegacyMagic[] = "QMPCKPT";
constexpr char kMagicStem[] = "QMPCKv";
constexpr size_t kMagicBytes = 8;

std::string magic_of(int version) {
  return std::string(kMagicStem) + char('0' + version / 10) + char('0' + version % 10);
}

struct Envelope {
  char magic[kMagicBytes];
  uint64_t payload_bytes, checksum;
};

}  // namespace

std::string seal_checkpoint(const std::string& payload) {
  Envelope e{};
  std::memcpy(e.magic, magic_of(kCheckpointVersion).data(), kMagicBytes);
  e.payload_bytes = payload.size();
  e.checksum = XXH3_64bits(payload.data(), payload.size());
  std::string out(sizeof e, '\0');
  std::memcpy(out.data(), &e, sizeof e);
  out += payload;
  return out;
}

CheckpointPayload open_checkpoint(const std::string& bytes, const std::string& path) {
  const std::string magic = bytes.substr(0, kMagicBytes);
  CheckpointPayload out;
  if (magic == std::string(kLegacyMagic) + "1" || magic == std::string(kLegacyMagic) + "2") {
    out.version = magic.back() - '0';
    out.payload = bytes.substr(kMagicBytes);
    return out;
  }
  const bool digits = magic.size() == kMagicBytes && std::isdigit(static_cast<unsigned char>(magic[6])) &&
                      std::isdigit(static_cast<unsigned char>(magic[7]));
  if (magic.rfind(kMagicStem, 0) != 0 || !digits) throw std::runtime_error(path + ": not a qmp checkpoint");
  out.version = (magic[6] - '0') * 10 + (magic[7] - '0');
  if (out.version < kFirstEnvelopeVersion || out.version > kCheckpointVersion)
    throw std::runtime_error(fmt::format("{}: checkpoint format version {}, this qmp reads versions 1 to {}", path,
                                         out.version, kCheckpointVersion));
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
