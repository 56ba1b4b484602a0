#include <gtest/gtest.h>

#include <hiscmsg/mocap_datagram_t.hpp>
#include <hiscmsg/raw_packet_t.hpp>

#include "capture/messages.hpp"

namespace hisc::capture {
namespace {

TEST(Messages, RawPacketEncodingIsWhatTheGeneratedDecoderReads) {
  const Bytes payload = {0, 1, 2, 255, 254};
  const SharedBytes e = encode_raw_packet({-5, 1797000000123456789}, 42, 7502, "169.254.0.2:7502", payload.data(),
                                          payload.size());
  hiscmsg::raw_packet_t m;
  ASSERT_EQ(m.decode(e->data(), 0, int(e->size())), int(e->size()));
  EXPECT_EQ(m.host_mono_ns, -5);
  EXPECT_EQ(m.host_real_ns, 1797000000123456789);
  EXPECT_EQ(m.seq, 42);
  EXPECT_EQ(m.port, 7502);
  EXPECT_EQ(m.source, "169.254.0.2:7502");
  EXPECT_EQ(m.nbytes, 5);
  EXPECT_EQ(m.data, payload);
  EXPECT_EQ(int(e->size()), m.getEncodedSize());
  const SharedBytes empty = encode_raw_packet({}, 0, 1, "", nullptr, 0);
  hiscmsg::raw_packet_t e0;
  ASSERT_EQ(e0.decode(empty->data(), 0, int(empty->size())), int(empty->size()));
  EXPECT_EQ(e0.nbytes, 0);
  EXPECT_TRUE(e0.data.empty());
}

TEST(Messages, MocapEncodingIsWhatTheGeneratedDecoderReads) {
  const Bytes payload(1480, 7);
  const SharedBytes e = encode_mocap({11, 22}, 3, 7012, "192.168.1.20:60000", {1, "second", 123456789012},
                                     payload.data(), payload.size());
  hiscmsg::mocap_datagram_t m;
  ASSERT_EQ(m.decode(e->data(), 0, int(e->size())), int(e->size()));
  EXPECT_EQ(m.host_mono_ns, 11);
  EXPECT_EQ(m.host_real_ns, 22);
  EXPECT_EQ(m.seq, 3);
  EXPECT_EQ(m.port, 7012);
  EXPECT_EQ(m.source, "192.168.1.20:60000");
  EXPECT_EQ(m.avatar_index, 1);
  EXPECT_EQ(m.avatar_name, "second");
  EXPECT_EQ(m.frame_index, 123456789012);
  EXPECT_EQ(m.data, payload);
  const SharedBytes unknown = encode_mocap({}, 0, 7012, "x", {}, payload.data(), 3);
  hiscmsg::mocap_datagram_t u;
  ASSERT_EQ(u.decode(unknown->data(), 0, int(unknown->size())), int(unknown->size()));
  EXPECT_EQ(u.avatar_index, -1);
  EXPECT_EQ(u.avatar_name, "");
  EXPECT_EQ(u.frame_index, -1);
  EXPECT_EQ(u.data, Bytes(3, 7));
}

}  // namespace
}  // namespace hisc::capture
