#pragma once
// The hardware start/stop button: a Linux input device (/dev/input/eventN or a by-id link), read as struct
// input_event records; a press (EV_KEY, value 1) of the configured key toggles recording. The device is reopened
// when it vanishes (a loose USB cable) and watched again when it returns.
#include <linux/input.h>

#include <atomic>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <thread>

namespace hisc::capture {

// KEY_ENTER, KEY_F12, KEY_SPACE, BTN_0, ... or a decimal code; nullopt for an unknown name.
std::optional<int> key_code(const std::string& name);

// Splits a byte stream into input_event records; a press of `code` calls on_press. Holds a partial record
// across calls, as a pipe may deliver one in pieces.
class InputEventDecoder {
 public:
  InputEventDecoder(int code, std::function<void()> on_press) : code_(code), on_press_(std::move(on_press)) {}
  void feed(const uint8_t* data, size_t size);
  void reset() { held_ = 0; }

 private:
  int code_;
  std::function<void()> on_press_;
  uint8_t partial_[sizeof(input_event)] = {};
  size_t held_ = 0;
};

class Button {
 public:
  // Throws hisc::Error for an unknown key name; a device that is not there yet is only waited for.
  Button(const std::string& device, const std::string& key, std::function<void()> on_press);
  ~Button();
  Button(const Button&) = delete;
  Button& operator=(const Button&) = delete;

 private:
  void run();
  std::string device_;
  InputEventDecoder decoder_;
  std::atomic<bool> quit_{false};
  std::thread thread_;
};

}  // namespace hisc::capture
