#include "capture/button.hpp"

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <iostream>
#include <utility>

#include "io/error.hpp"

namespace hisc::capture {

namespace {

constexpr std::pair<const char*, int> kKeys[] = {
    {"KEY_ENTER", KEY_ENTER},       {"KEY_KPENTER", KEY_KPENTER},   {"KEY_SPACE", KEY_SPACE},
    {"KEY_ESC", KEY_ESC},           {"KEY_TAB", KEY_TAB},           {"KEY_BACKSPACE", KEY_BACKSPACE},
    {"KEY_F1", KEY_F1},             {"KEY_F2", KEY_F2},             {"KEY_F3", KEY_F3},
    {"KEY_F4", KEY_F4},             {"KEY_F5", KEY_F5},             {"KEY_F6", KEY_F6},
    {"KEY_F7", KEY_F7},             {"KEY_F8", KEY_F8},             {"KEY_F9", KEY_F9},
    {"KEY_F10", KEY_F10},           {"KEY_F11", KEY_F11},           {"KEY_F12", KEY_F12},
    {"KEY_UP", KEY_UP},             {"KEY_DOWN", KEY_DOWN},         {"KEY_LEFT", KEY_LEFT},
    {"KEY_RIGHT", KEY_RIGHT},       {"KEY_PLAYPAUSE", KEY_PLAYPAUSE}, {"KEY_RECORD", KEY_RECORD},
    {"KEY_VOLUMEUP", KEY_VOLUMEUP}, {"KEY_VOLUMEDOWN", KEY_VOLUMEDOWN}, {"KEY_POWER", KEY_POWER},
    {"KEY_A", KEY_A},               {"KEY_B", KEY_B},               {"KEY_R", KEY_R},
    {"KEY_S", KEY_S},               {"KEY_1", KEY_1},               {"KEY_0", KEY_0},
    {"BTN_0", BTN_0},               {"BTN_1", BTN_1},               {"BTN_LEFT", BTN_LEFT},
    {"BTN_RIGHT", BTN_RIGHT},       {"BTN_MIDDLE", BTN_MIDDLE},     {"BTN_TRIGGER", BTN_TRIGGER},
};

constexpr auto kReopenPause = std::chrono::seconds(1);

}  // namespace

std::optional<int> key_code(const std::string& name) {
  for (const auto& [n, code] : kKeys)
    if (name == n) return code;
  if (!name.empty() && name.size() <= 4 && name.find_first_not_of("0123456789") == std::string::npos) {
    const int code = std::stoi(name);
    if (code <= KEY_MAX) return code;
  }
  return std::nullopt;
}

void InputEventDecoder::feed(const uint8_t* data, size_t size) {
  while (size > 0) {
    const size_t take = std::min(size, sizeof(input_event) - held_);
    std::memcpy(partial_ + held_, data, take);
    held_ += take;
    data += take;
    size -= take;
    if (held_ < sizeof(input_event)) return;
    held_ = 0;
    input_event e;
    std::memcpy(&e, partial_, sizeof e);
    // value 1 is the press; 0 the release and 2 the auto-repeat of a held key, neither of which toggles.
    if (e.type == EV_KEY && e.code == code_ && e.value == 1) on_press_();
  }
}

Button::Button(const std::string& device, const std::string& key, std::function<void()> on_press)
    : device_(device), decoder_([&] {
        const auto code = key_code(key);
        if (!code) throw Error("button key \"" + key + "\": not a known key name (e.g. KEY_ENTER, KEY_F12)");
        return *code;
      }(), std::move(on_press)) {
  thread_ = std::thread([this] { run(); });
}

Button::~Button() {
  quit_ = true;
  thread_.join();
}

void Button::run() {
  bool told_missing = false;
  while (!quit_) {
    // Non-blocking so that a FIFO without a writer yet does not hold the thread.
    const int fd = open(device_.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      if (!told_missing) std::cerr << "hisc-capture: button " << device_ << ": " << std::strerror(errno)
                                   << " (waiting for it)" << std::endl;
      told_missing = true;
      for (int i = 0; i < 10 && !quit_; ++i) std::this_thread::sleep_for(kReopenPause / 10);
      continue;
    }
    if (told_missing) std::cerr << "hisc-capture: button " << device_ << ": open" << std::endl;
    told_missing = false;
    decoder_.reset();
    uint8_t buf[sizeof(input_event) * 16];
    bool gone = false;
    while (!quit_ && !gone) {
      pollfd p{fd, POLLIN, 0};
      const int r = poll(&p, 1, 100);
      if (r < 0 && errno != EINTR) break;
      if (r <= 0) continue;
      const ssize_t n = read(fd, buf, sizeof buf);
      if (n > 0) decoder_.feed(buf, size_t(n));
      else if (n == 0 || (errno != EAGAIN && errno != EINTR)) gone = true;  // unplugged (ENODEV), or the FIFO closed
    }
    close(fd);
    if (gone && !quit_) {
      std::cerr << "hisc-capture: button " << device_ << ": gone, reopening" << std::endl;
      std::this_thread::sleep_for(kReopenPause / 10);
    }
  }
}

}  // namespace hisc::capture
