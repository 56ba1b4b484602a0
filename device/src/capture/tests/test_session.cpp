#include <gtest/gtest.h>

#include <sys/resource.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <hiscmsg/sensor_metadata_t.hpp>
#include <thread>

#include "capture/atomic_file.hpp"
#include "capture/clock.hpp"
#include "capture/log_session.hpp"
#include "capture/log_writer.hpp"
#include "io/lcm_log_reader.hpp"
#include "test_util.hpp"

namespace hisc::capture {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

MetadataPtr rig_metadata() { return read_metadata_file(test::repo("common/config/ouster_os1_128.json")); }

Event packet(int stream, size_t size, uint8_t fill) {
  return {kChannelLidar, stream, 1797000000000000, std::make_shared<Bytes>(size, fill)};
}

std::vector<io::LcmEvent> read_all(const std::string& path) {
  io::LcmLogReader reader(path);
  std::vector<io::LcmEvent> out;
  io::LcmEvent e;
  while (reader.next(e)) out.push_back(e);
  return out;
}

std::vector<std::string> files_of(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& p : fs::directory_iterator(dir))
    if (p.path().extension() == ".lcm") out.push_back(p.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Session, NameIsTheUtcStartSecond) {
  EXPECT_EQ(session_name(int64_t(1797158560) * 1000000000 + 999999999), "20261213-104240");
}

TEST(Session, RotatesBySizeAndEveryFileOpensWithTheMetadata) {
  const std::string out = test::scratch("rotate");
  SessionLimits limits;
  limits.rotate_bytes = 100000;
  const auto metadata = rig_metadata();
  LogSession s(out, real_now_ns(), 0, limits, metadata, 1);
  for (int i = 0; i < 100; ++i) s.write(packet(0, 9000, uint8_t(i)), 0);
  s.close();
  const auto files = files_of(s.dir());
  ASSERT_GE(files.size(), 9u);
  int packets = 0;
  for (size_t f = 0; f < files.size(); ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "capture-%04zu.lcm", f);
    EXPECT_EQ(fs::path(files[f]).filename().string(), name);
    EXPECT_LE(fs::file_size(files[f]), 100000u);
    const auto events = read_all(files[f]);
    ASSERT_FALSE(events.empty());
    EXPECT_EQ(events[0].channel, kChannelMetadata);
    hiscmsg::sensor_metadata_t m;
    ASSERT_GT(m.decode(events[0].data.data(), 0, int(events[0].data.size())), 0);
    EXPECT_EQ(m.json, metadata->json_text);
    EXPECT_EQ(m.serial, "122246000293");
    EXPECT_EQ(m.init_id, 1629346);
    for (size_t k = 1; k < events.size(); ++k) {
      EXPECT_EQ(events[k].channel, kChannelLidar);
      EXPECT_EQ(events[k].data, Bytes(9000, uint8_t(packets)));
      ++packets;
    }
  }
  EXPECT_EQ(packets, 100);
  EXPECT_EQ(s.logged()[0], 100);
  int64_t bytes = 0;
  for (const auto& f : s.files()) bytes += f.bytes;
  EXPECT_EQ(bytes, s.bytes());
}

TEST(Session, RotatesByAgeAndRepeatsTheMetadata) {
  const std::string out = test::scratch("age");
  SessionLimits limits;
  limits.rotate_ns = 10'000'000'000;
  limits.metadata_repeat_ns = 3'000'000'000;
  LogSession s(out, real_now_ns(), 0, limits, rig_metadata(), 1);
  for (int i = 0; i < 25; ++i) s.write(packet(0, 10, 1), int64_t(i) * 1'000'000'000);  // one a second
  s.close();
  const auto files = files_of(s.dir());
  ASSERT_EQ(files.size(), 3u);  // 0-9 s, 10-19 s, 20-24 s
  std::vector<std::string> channels;
  for (const auto& e : read_all(files[0])) channels.push_back(e.channel);
  // metadata at 0, 3, 6 and 9 s, before the packet of that second
  const std::vector<std::string> expected = {kChannelMetadata, kChannelLidar, kChannelLidar, kChannelLidar,
                                             kChannelMetadata, kChannelLidar, kChannelLidar, kChannelLidar,
                                             kChannelMetadata, kChannelLidar, kChannelLidar, kChannelLidar,
                                             kChannelMetadata, kChannelLidar};
  EXPECT_EQ(channels, expected);
  EXPECT_EQ(read_all(files[2]).size(), 1u + 5u + 1u);  // metadata, 20..24 s, metadata repeated at 23 s
}

TEST(Session, NeverReusesAFolder) {
  const std::string out = test::scratch("folders");
  const int64_t t = real_now_ns();
  LogSession a(out, t, 0, {}, nullptr, 1);
  LogSession b(out, t, 0, {}, nullptr, 1);
  EXPECT_NE(a.dir(), b.dir());
  EXPECT_EQ(b.name(), a.name() + "-2");
}

TEST(Manifest, ReplacedAtomically) {
  const std::string path = test::scratch("atomic") + "manifest.json";
  write_file_atomically(path, Json{{"n", 0}}.dump());
  std::atomic<bool> done{false};
  std::atomic<int> reads{0}, broken{0};
  std::thread reader([&] {
    while (!done) {
      const auto j = Json::parse(test::read_text(path), nullptr, false);
      if (j.is_discarded()) ++broken;
      ++reads;
    }
  });
  for (int i = 1; i <= 100; ++i) write_file_atomically(path, Json{{"n", i}, {"pad", std::string(size_t(i) * 100, 'x')}}.dump());
  done = true;
  reader.join();
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(broken.load(), 0);
  EXPECT_EQ(Json::parse(test::read_text(path))["n"], 100);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

WriterConfig writer_config(const std::string& out) {
  WriterConfig c;
  c.output_dir = out;
  c.flush_ns = 100'000'000;
  c.rig = {{"lidar_mode", "1024x20"}};
  c.stream_names = {"ouster_lidar", "mocap/wearer"};
  return c;
}

TEST(Writer, RecordsAQueuedSessionAndWritesTheManifest) {
  const std::string out = test::scratch("writer");
  std::atomic<int64_t> gaps{3};
  LogWriter w(writer_config(out), [&] {
    return std::vector<StreamTotals>{{"ouster_lidar", 0, gaps.load(), 0}, {"mocap/wearer", 0, 0, 0}};
  });
  EXPECT_EQ(w.push(packet(0, 10, 1)), Push::not_recording);
  ASSERT_EQ(w.start(rig_metadata()), "");
  const std::string dir = w.status().session_dir;
  EXPECT_TRUE(w.recording());
  for (int i = 0; i < 20; ++i) EXPECT_EQ(w.push(packet(i % 2, 100, uint8_t(i))), Push::queued);
  gaps = 5;
  w.stop("request");
  EXPECT_FALSE(w.recording());
  const Json m = Json::parse(test::read_text(dir + "/manifest.json"));
  EXPECT_EQ(m["session"], fs::path(dir).filename().string());
  EXPECT_EQ(m["stop_reason"], "request");
  EXPECT_EQ(m["rig"]["lidar_mode"], "1024x20");
  EXPECT_EQ(m["sensor_metadata"]["sensor_info"]["prod_sn"], "122246000293");
  EXPECT_EQ(m["streams"]["ouster_lidar"]["count"], 10);
  EXPECT_EQ(m["streams"]["ouster_lidar"]["gaps"], 2);  // only those of this session
  EXPECT_EQ(m["streams"]["mocap/wearer"]["count"], 10);
  ASSERT_EQ(m["files"].size(), 1u);
  EXPECT_EQ(m["files"][0]["events"], 21);
  EXPECT_LE(m["start_real_ns"].get<int64_t>(), m["stop_real_ns"].get<int64_t>());
  EXPECT_EQ(read_all(dir + "/capture-0000.lcm").size(), 21u);
  EXPECT_EQ(w.push(packet(0, 10, 1)), Push::not_recording);
}

TEST(Writer, DataReachesTheFileWithinTheFlushInterval) {
  const std::string out = test::scratch("flush");
  LogWriter w(writer_config(out), [] { return std::vector<StreamTotals>(2); });
  ASSERT_EQ(w.start(nullptr), "");
  const std::string file = w.status().log_file;
  for (int i = 0; i < 5; ++i) w.push(packet(0, 1000, 2));
  // No close: the file is read while the writer is still recording, as after a crash.
  for (int i = 0; i < 40 && fs::file_size(file) < 5 * 1000; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  EXPECT_EQ(read_all(file).size(), 5u);
}

TEST(Writer, RefusesToStartBelowTheFreeSpaceLimit) {
  const std::string out = test::scratch("full");
  WriterConfig c = writer_config(out);
  c.min_free_bytes = int64_t(1) << 60;
  LogWriter w(c, [] { return std::vector<StreamTotals>(2); });
  const std::string why = w.start(nullptr);
  EXPECT_EQ(why.rfind("disk full: ", 0), 0u) << why;
  EXPECT_FALSE(w.recording());
  EXPECT_TRUE(fs::is_empty(out));
}

TEST(Writer, FullQueueDropsInsteadOfWaiting) {
  const std::string out = test::scratch("queue");
  WriterConfig c = writer_config(out);
  c.queue_bytes = 1000;
  LogWriter w(c, [] { return std::vector<StreamTotals>(2); });
  ASSERT_EQ(w.start(nullptr), "");
  int full = 0;
  for (int i = 0; i < 1000; ++i) full += w.push(packet(0, 600, 1)) == Push::full;
  EXPECT_GT(full, 0);
  w.stop("request");
}

TEST(Writer, AFailedWriteStopsTheSessionAndKeepsWhatWasSynced) {
  const std::string out = test::scratch("efbig");
  WriterConfig c = writer_config(out);
  c.flush_ns = 1;  // a sync after every batch
  LogWriter w(c, [] { return std::vector<StreamTotals>(2); });
  ASSERT_EQ(w.start(nullptr), "");
  const std::string dir = w.status().session_dir;
  // Files of this process may not grow past 300 kB: writes beyond fail (EFBIG), as they would on a full disk.
  rlimit old{};
  getrlimit(RLIMIT_FSIZE, &old);
  signal(SIGXFSZ, SIG_IGN);
  rlimit small = old;
  small.rlim_cur = 300000;
  setrlimit(RLIMIT_FSIZE, &small);
  for (int i = 0; i < 400 && w.recording(); ++i) {
    w.push(packet(0, 2000, uint8_t(i)));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  // The stop is over once the status names its reason (the manifest is written before).
  for (int i = 0; i < 200 && w.status().stop_reason.empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  setrlimit(RLIMIT_FSIZE, &old);
  ASSERT_FALSE(w.recording());
  EXPECT_EQ(w.status().stop_reason, "write_error");
  const Json m = Json::parse(test::read_text(dir + "/manifest.json"));
  EXPECT_EQ(m["stop_reason"], "write_error");
  const auto events = read_all(dir + "/capture-0000.lcm");  // whole events only, no damaged tail
  EXPECT_GT(events.size(), 50u);
  EXPECT_EQ(m["files"][0]["events"], int64_t(events.size()));
  EXPECT_EQ(m["files"][0]["bytes"], int64_t(fs::file_size(dir + "/capture-0000.lcm")));
  for (size_t i = 0; i < events.size(); ++i) EXPECT_EQ(events[i].data, Bytes(2000, uint8_t(i)));
}

}  // namespace
}  // namespace hisc::capture
