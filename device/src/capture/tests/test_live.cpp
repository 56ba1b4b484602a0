// The live parts for the phone page: the top-view map's cells, versions and decimation; the status read back from
// ODOMETRY and SYNC messages; one server-sent event.
#include <gtest/gtest.h>
#include <hiscmsg/odometry_pose_t.hpp>
#include <hiscmsg/sync_event_t.hpp>

#include <cmath>

#include "capture/event_stream.hpp"
#include "capture/live_map.hpp"
#include "capture/live_status.hpp"

namespace hisc::capture {
namespace {

using odometry::Points;
using odometry::Pose;
using odometry::Vec3;

// A room seen from a sensor 1.7 m above its floor: the floor around it and a wall 3 m ahead, in the sensor frame.
Points room_scan() {
  Points p;
  for (double x = -3; x <= 3; x += 0.05)
    for (double y = -3; y <= 3; y += 0.05) p.emplace_back(x, y, -1.7);
  for (double y = -2; y <= 2; y += 0.02)
    for (double z = -1.7; z <= 1.0; z += 0.02) p.emplace_back(3.1, y, z);
  return p;
}

TEST(LiveMap, WallsAreCellsAndTheFloorIsNot) {
  LiveMap map;
  map.add_scan(room_scan(), Pose::Identity());
  const auto j = map.json(0);
  const auto cells = j["cells"].get<std::vector<int>>();
  ASSERT_GT(cells.size(), 2u * 10);
  for (size_t i = 0; i < cells.size(); i += 2) EXPECT_EQ(cells[i], 12) << "x cell of the wall at 3.1 m";
  EXPECT_EQ(j["version"].get<int64_t>(), int64_t(cells.size() / 2));
  EXPECT_EQ(j["pose"], nlohmann::json({0.0, 0.0, 0.0}));
  EXPECT_FALSE(j["reset"].get<bool>());
}

TEST(LiveMap, OnlyNewCellsSinceAVersionAndResetAfterARestart) {
  LiveMap map;
  map.add_scan(room_scan(), Pose::Identity());
  const int64_t v = map.version();
  map.add_scan(room_scan(), Pose::Identity());
  EXPECT_TRUE(map.json(v)["cells"].empty());  // the same wall again adds nothing
  Pose moved = Pose::Identity();
  moved.translation() = Vec3(0, 10, 0);
  map.add_scan(room_scan(), moved);
  EXPECT_GT(map.json(v)["cells"].size(), 0u);
  EXPECT_LT(map.json(v)["cells"].size(), map.json(0)["cells"].size());
  map.reset();
  const auto after = map.json(map.version() + 5);  // a client ahead of the restarted map
  EXPECT_TRUE(after["reset"].get<bool>());
  EXPECT_TRUE(after["cells"].empty());
  EXPECT_TRUE(after["trajectory"].empty());
}

TEST(LiveMap, TrajectoryAndScanAreDecimatedAndEndAtThePose) {
  LiveMap map;
  Pose pose = Pose::Identity();
  for (int i = 0; i < 4999; ++i) {
    pose.translation() = Vec3(0.01 * i, 0, 0);
    map.add_scan(i == 4998 ? room_scan() : Points{}, pose);
  }
  const auto j = map.json(0);
  EXPECT_LE(j["trajectory"].size(), 2u * 2001);
  EXPECT_GE(j["trajectory"].size(), 2u * 1000);
  EXPECT_NEAR(j["trajectory"][j["trajectory"].size() - 2].get<double>(), 49.98, 1e-9);
  EXPECT_LE(j["scan"].size(), 2u * 1500);
  EXPECT_GT(j["scan"].size(), 2u * 500);
}

TEST(LiveStatus, OdometryAndSyncFromTheirMessages) {
  LiveStatus s;
  EXPECT_TRUE(s.odometry(0).is_null());
  EXPECT_TRUE(s.sync_events().empty());
  for (int i = 0; i < 30; ++i) {
    hiscmsg::odometry_pose_t pose{};
    pose.state = i < 29 ? pose.STATE_TRACKING : pose.STATE_DEGRADED;
    pose.processing_ms = 12.5f;
    pose.skipped_scans = i % 10 == 0;
    Bytes b(size_t(pose.getEncodedSize()));
    pose.encode(b.data(), 0, int(b.size()));
    s.on_message("ODOMETRY", b, int64_t(i) * 50000000);
  }
  const auto o = s.odometry(int64_t(29) * 50000000);
  EXPECT_EQ(o["state"], "degraded");
  EXPECT_DOUBLE_EQ(o["processing_ms"].get<double>(), 12.5);
  EXPECT_EQ(o["skipped_scans"].get<int64_t>(), 3);
  EXPECT_DOUBLE_EQ(o["rate_hz"].get<double>(), 20.0);

  for (double height : {0.2, 0.25}) {  // a higher hop of the same jump replaces the event
    hiscmsg::sync_event_t e{};
    e.stream = "wearer";
    e.kind = e.KIND_START;
    e.peak_time_ns = int64_t(height * 1e9);
    e.peak_height = height;
    Bytes b(size_t(e.getEncodedSize()));
    e.encode(b.data(), 0, int(b.size()));
    s.on_message("SYNC", b, 0);
  }
  const auto events = s.sync_events();
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0], nlohmann::json({{"stream", "wearer"}, {"kind", "start"}, {"peak_time_ns", 250000000},
                                       {"peak_height", 0.25}}));
}

TEST(EventStream, OneEventIsOneDataLine) {
  EXPECT_EQ(sse_event("status", {{"message", "a\nb"}}), "event: status\ndata: {\"message\":\"a\\nb\"}\n\n");
}

}  // namespace
}  // namespace hisc::capture
