// hisc-ouster-dump end to end: the arrays it writes, its exit codes and its one-line errors.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>

#include "io/npz_reader.hpp"
#include "shared_data.hpp"

namespace {

struct ToolRun {
  int code;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

ToolRun run(const std::string& args) {
  const std::string out = hisc::test::scratch_dir() + "dump_stdout.txt";
  const std::string err = hisc::test::scratch_dir() + "dump_stderr.txt";
  const int status = std::system((std::string(HISC_OUSTER_DUMP) + " " + args + " >" + out + " 2>" + err).c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

TEST(OusterDumpTool, WritesEveryArrayWithItsDtype) {
  const std::string dir = hisc::test::scratch_dir() + "dump_crc";
  std::filesystem::remove_all(dir);
  const ToolRun r = run(hisc::test::ouster_pcaps() + "crc_test.pcap -o " + dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("2 frames (1 complete, 1 partial), 10 IMU samples"), std::string::npos) << r.out;
  const auto npz = hisc::io::read_npz(hisc::test::ouster_reference() + "crc_test.npz");
  for (const auto& [name, ref] : npz) {
    const auto mine = hisc::io::read_npy(dir + "/" + name + ".npy");
    EXPECT_EQ(mine.descr, ref.descr) << name;
    EXPECT_EQ(mine.shape, ref.shape) << name;
    if (name != "xyz") EXPECT_EQ(mine.data, ref.data) << name;
  }
  const auto complete = hisc::io::read_npy(dir + "/frame_complete.npy");
  EXPECT_EQ(complete.descr, "|b1");
  EXPECT_EQ(complete.data, (hisc::io::Bytes{1, 0}));
}

TEST(OusterDumpTool, EmptyCaptureSaysSoAndWritesNothing) {
  const std::string dir = hisc::test::scratch_dir() + "dump_empty";
  std::filesystem::remove_all(dir);
  const std::string pcap = hisc::test::ouster_pcaps() + "empty_pcap.pcap";
  const ToolRun r = run(pcap + " -o " + dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "hisc-ouster-dump: error: " + pcap + ": no Ouster packets\n");
  EXPECT_FALSE(std::filesystem::exists(dir));
}

TEST(OusterDumpTool, WrongMetadataSaysHowManyDatagramsItSaw) {
  const std::string pcap = hisc::test::ouster_pcaps() + "crc_test.pcap";
  const ToolRun r = run(pcap + " --meta " + hisc::test::ouster_pcaps() + "imu_zm_no_lidar_0.json -o " +
                        hisc::test::scratch_dir() + "dump_wrong");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "hisc-ouster-dump: error: " + pcap + ": no Ouster packets among its 44 datagrams (wrong --meta?)\n");
}

TEST(OusterDumpTool, DamagedTailIsAWarningAndEverythingBeforeItIsWritten) {
  const std::string whole = slurp(hisc::test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10_lb_n3.pcap");
  const std::string cut = hisc::test::scratch_dir() + "cut.pcap", dir = hisc::test::scratch_dir() + "dump_cut";
  std::ofstream(cut, std::ios::binary).write(whole.data(), std::streamsize(whole.size() * 3 / 4));
  const ToolRun r = run(cut + " --meta " + hisc::test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10.json -o " + dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.err.find("hisc-ouster-dump: warning: " + cut + ": damaged after record "), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1);
  const auto ids = hisc::io::read_npy(dir + "/frame_id.npy").values<int64_t>();
  EXPECT_EQ(ids, (std::vector<int64_t>{1795, 1796, 1797}));
  EXPECT_EQ(hisc::io::read_npy(dir + "/frame_complete.npy").data, (hisc::io::Bytes{1, 1, 0}));
}

TEST(OusterDumpTool, ErrorsAreOneLineWithExitCode2) {
  const std::string dir = hisc::test::scratch_dir() + "dump_bad";
  ToolRun r = run("");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.find("hisc-ouster-dump: error: "), 0u) << r.err;
  r = run(hisc::test::ouster_pcaps() + "crc_test.pcap -o " + dir + " --bogus");
  EXPECT_EQ(r.code, 2);
  const std::string malformed = hisc::test::ouster_metadata() + "malformed/incomplete_no_calref_nonlegacy.json";
  r = run(hisc::test::ouster_pcaps() + "crc_test.pcap --meta " + malformed + " -o " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "hisc-ouster-dump: error: " + malformed +
                       ": calibration_status: missing (the nested form needs all 7 sections, this file has 6)\n");
  r = run("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--meta"), std::string::npos);
}

}  // namespace
