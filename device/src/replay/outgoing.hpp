#pragma once
// What the replay sends: one datagram, the stream (and so the port) it goes to, and its time on the recording.
#include <cstdint>

#include "io/datagram.hpp"

namespace hisc::replay {

enum class Stream { lidar, imu, mocap };
constexpr int kStreams = 3;
const char* name(Stream s);

struct Outgoing {
  int64_t time_ns = 0;  // from the start of the recording
  Stream stream = Stream::lidar;
  io::Bytes payload;
};

// A recording's datagrams in time order, read lazily (a 60 s capture is 2 GB).
class Source {
 public:
  virtual ~Source() = default;
  // The next datagram; false at the end. Throws hisc::Error where the file is damaged, after all before it.
  virtual bool next(Outgoing& out) = 0;
  // Back to the first datagram, for --loop.
  virtual void rewind() = 0;
};

}  // namespace hisc::replay
