#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <chrono>
#include <thread>

#include "capture/button.hpp"
#include "io/error.hpp"
#include "test_util.hpp"

namespace hisc::capture {
namespace {

input_event key(int code, int value, int type = EV_KEY) {
  input_event e{};
  e.type = uint16_t(type);
  e.code = uint16_t(code);
  e.value = value;
  return e;
}

std::vector<uint8_t> bytes_of(const std::vector<input_event>& events) {
  std::vector<uint8_t> out(events.size() * sizeof(input_event));
  std::memcpy(out.data(), events.data(), out.size());
  return out;
}

TEST(InputEvent, KeyNames) {
  EXPECT_EQ(key_code("KEY_ENTER"), KEY_ENTER);
  EXPECT_EQ(key_code("KEY_F12"), KEY_F12);
  EXPECT_EQ(key_code("KEY_SPACE"), KEY_SPACE);
  EXPECT_EQ(key_code("28"), 28);
  EXPECT_EQ(key_code("KEY_NOPE"), std::nullopt);
  EXPECT_EQ(key_code(""), std::nullopt);
  EXPECT_THROW(Button("/nonexistent", "KEY_NOPE", [] {}), Error);
}

TEST(InputEvent, OnlyAPressOfTheKeyCounts) {
  int presses = 0;
  InputEventDecoder d(KEY_F12, [&] { ++presses; });
  // A keyboard's report: scan code (EV_MSC), key down, sync; auto-repeat; key up; another key.
  const auto stream = bytes_of({key(4, 0x70045, EV_MSC), key(KEY_F12, 1), key(SYN_REPORT, 0, EV_SYN),
                                key(KEY_F12, 2), key(KEY_F12, 2), key(KEY_F12, 0), key(KEY_ENTER, 1),
                                key(KEY_F12, 1), key(KEY_F12, 0)});
  // fed in uneven pieces, as a pipe may deliver them
  for (size_t at = 0; at < stream.size(); at += 7) d.feed(stream.data() + at, std::min<size_t>(7, stream.size() - at));
  EXPECT_EQ(presses, 2);
}

TEST(InputEvent, ButtonReadsADeviceAndReopensItWhenItComesBack) {
  const std::string fifo = test::scratch("button") + "event0";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  std::atomic<int> presses{0};
  Button button(fifo, "KEY_ENTER", [&] { ++presses; });
  for (int round = 1; round <= 2; ++round) {
    // Each round the "device" is opened, pressed once and closed (unplugged).
    const int fd = open(fifo.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    const auto press = bytes_of({key(KEY_ENTER, 1), key(KEY_ENTER, 0)});
    ASSERT_EQ(write(fd, press.data(), press.size()), ssize_t(press.size()));
    for (int i = 0; i < 100 && presses < round; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    close(fd);
    EXPECT_EQ(presses.load(), round);
  }
}

}  // namespace
}  // namespace hisc::capture
