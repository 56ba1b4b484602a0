#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <hiscmsg/raw_packet_t.hpp>

#include "capture/event_log_file.hpp"
#include "io/error.hpp"
#include "io/lcm_log_reader.hpp"
#include "test_util.hpp"

namespace hisc::capture {
namespace {

struct Written {
  std::string channel;
  int64_t timestamp_us;
  Bytes data;
};

std::vector<Written> sample_events() {
  std::vector<Written> out;
  for (int i = 0; i < 50; ++i) {
    Bytes data(size_t(i * 997 % 40000));
    for (size_t k = 0; k < data.size(); ++k) data[k] = uint8_t(k * 31 + i);
    out.push_back({i % 3 ? "OUSTER_LIDAR" : "MOCAP", 1797000000000000 + i * 781, data});
  }
  out.push_back({"EMPTY", 5, {}});
  return out;
}

std::string write_log(const std::string& path, const std::vector<Written>& events) {
  EventLogFile f(path);
  for (const auto& e : events) f.write(e.channel, e.timestamp_us, e.data.data(), e.data.size());
  f.close();
  return path;
}

TEST(EventLog, ReadBackByTheDesktopReader) {
  const auto events = sample_events();
  const std::string path = write_log(test::scratch("evlog") + "a.lcm", events);
  io::LcmLogReader reader(path);
  io::LcmEvent e;
  size_t n = 0;
  int64_t bytes = 0;
  while (reader.next(e)) {
    ASSERT_LT(n, events.size());
    EXPECT_EQ(e.channel, events[n].channel);
    EXPECT_EQ(e.timestamp_us, events[n].timestamp_us);
    EXPECT_EQ(e.data, events[n].data);
    bytes += int64_t(EventLogFile::event_size(e.channel.size(), e.data.size()));
    ++n;
  }
  EXPECT_EQ(n, events.size());
  EXPECT_EQ(int64_t(std::filesystem::file_size(path)), bytes);
}

TEST(EventLog, NeverOpensAnExistingFile) {
  const std::string path = write_log(test::scratch("evlog_excl") + "a.lcm", sample_events());
  EXPECT_THROW(EventLogFile{path}, Error);
}

TEST(EventLog, CutLastEventLeavesEveryEarlierOne) {
  const auto events = sample_events();
  const std::string path = write_log(test::scratch("evlog_cut") + "a.lcm", events);
  // What a crash in the middle of the last write leaves behind.
  const auto size = std::filesystem::file_size(path);
  ASSERT_EQ(truncate(path.c_str(), off_t(size - 3)), 0);
  io::LcmLogReader reader(path);
  io::LcmEvent e;
  size_t n = 0;
  try {
    while (reader.next(e)) ++n;
  } catch (const Error&) {
  }
  EXPECT_EQ(n, events.size() - 1);
}

TEST(EventLog, ReadBackByPythonLcmEventLog) {
  if (!std::filesystem::exists(HISC_PYTHON)) GTEST_SKIP() << "no " HISC_PYTHON;
  hiscmsg::raw_packet_t m;
  m.host_mono_ns = 123456789;
  m.host_real_ns = 1797000000123456789;
  m.seq = 7;
  m.port = 7502;
  m.source = "127.0.0.1:5000";
  m.data = {1, 2, 3, 250};
  m.nbytes = 4;
  const SharedBytes encoded = encode_message(m);
  const std::string dir = test::scratch("evlog_py");
  const std::string path = write_log(dir + "a.lcm", {{"OUSTER_LIDAR", 1797000000123456, *encoded}, {"X", 9, {7}}});
  const std::string script = dir + "read.py";
  test::write_text(script,
                   "import sys, lcm\n"
                   "from hiscmsg import raw_packet_t\n"
                   "ev = list(lcm.EventLog(sys.argv[1], 'r'))\n"
                   "assert [e.channel for e in ev] == ['OUSTER_LIDAR', 'X'], ev\n"
                   "assert [e.eventnum for e in ev] == [0, 1]\n"
                   "assert ev[0].timestamp == 1797000000123456 and ev[1].data == b'\\x07'\n"
                   "m = raw_packet_t.decode(ev[0].data)\n"
                   "assert (m.seq, m.port, m.source, bytes(m.data)) == (7, 7502, '127.0.0.1:5000', b'\\x01\\x02\\x03\\xfa')\n"
                   "assert m.host_mono_ns == 123456789\n");
  const std::string cmd = std::string(HISC_PYTHON) + " " + script + " " + path + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

}  // namespace
}  // namespace hisc::capture
