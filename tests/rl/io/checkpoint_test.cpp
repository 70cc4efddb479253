// The checkpoint envelope: every damaged file is refused before its payload is read.
#include "rl/io/checkpoint.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <stdexcept>

namespace qmp::rl::io {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::string& bytes) {
  try {
    open_checkpoint(bytes, "ck.bin");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

const std::string kPayload = "the config\0\1\2 and the learner's state, with every byte value \xff\x80";

TEST(Checkpoint, SealedPayloadOpensAsIs) {
  const CheckpointPayload c = open_checkpoint(seal_checkpoint(kPayload), "ck.bin");
  EXPECT_EQ(c.version, kCheckpointVersion);
  EXPECT_EQ(c.payload, kPayload);
  EXPECT_EQ(open_checkpoint(seal_checkpoint(""), "ck.bin").payload, "");
}

TEST(Checkpoint, EveryFlippedBitIsRefused) {
  const std::string sealed = seal_checkpoint(kPayload);
  for (size_t i = 0; i < sealed.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::string damaged = sealed;
      damaged[i] = char(damaged[i] ^ (1 << bit));
      const std::string e = error_of(damaged);
      EXPECT_THAT(e, HasSubstr("ck.bin: ")) << "byte " << i << " bit " << bit;
    }
}

TEST(Checkpoint, EveryCutAndAnExtensionAreRefused) {
  const std::string sealed = seal_checkpoint(kPayload);
  for (size_t n = 0; n < sealed.size(); ++n) EXPECT_NE(error_of(sealed.substr(0, n)), "") << "cut at " << n;
  EXPECT_THAT(error_of(sealed.substr(0, sealed.size() - 1)), HasSubstr("cut or extended"));
  EXPECT_THAT(error_of(sealed + "x"), HasSubstr("cut or extended"));
}

TEST(Checkpoint, NamesWhatIsWrong) {
  EXPECT_THAT(error_of("PK\3\4 a zip file, say"), HasSubstr("ck.bin: not a qmp checkpoint"));
  std::string damaged = seal_checkpoint(kPayload);
  damaged.back() = char(damaged.back() ^ 1);
  EXPECT_THAT(error_of(damaged), HasSubstr("checksum mismatch"));
  std::string future = seal_checkpoint(kPayload);
  future[6] = '1';  // "QMPCKv04" -> "QMPCKv14"
  EXPECT_THAT(error_of(future), HasSubstr("format version 14, this qmp reads versions 1 to 4"));
  std::string before_envelopes = seal_checkpoint(kPayload);
  before_envelopes[7] = '2';  // "QMPCKv02": versions 1 and 2 never had the envelope
  EXPECT_THAT(error_of(before_envelopes), HasSubstr("format version 2, this qmp reads versions 1 to 4"));
}

TEST(Checkpoint, LegacyVersionsOpenWithoutAnEnvelope) {
  for (const char* magic : {"QMPCKPT1", "QMPCKPT2"}) {
    const CheckpointPayload c = open_checkpoint(std::string(magic) + kPayload, "ck.bin");
    EXPECT_EQ(c.version, magic[7] - '0');
    EXPECT_EQ(c.payload, kPayload);
  }
}

}  // namespace
}  // namespace qmp::rl::io
