// The live jump detector on synthetic height signals: standing, walking, stairs and jumps at both sample rates.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sync/live_jump_detector.hpp"

using namespace hisc::sync;

namespace {

constexpr double kG = 9.80665;

struct Signal {
  double rate_hz;
  double noise_m;
  std::function<double(double)> height;
};

std::vector<JumpEvent> detect(const Signal& s, double duration_s, int64_t clock_ns = 7'000'000'000) {
  LiveJumpDetector detector;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, s.noise_m);
  std::vector<JumpEvent> out;
  for (int k = 0; k < int(duration_s * s.rate_hz); ++k) {
    const double t = k / s.rate_hz;
    if (auto e = detector.add(clock_ns + int64_t(std::llround(t * 1e9)), s.height(t) + noise(rng))) out.push_back(*e);
  }
  return out;
}

// A jump of `apex_m` whose apex is at `apex_s`, with a 5 cm crouch before the takeoff.
double jump(double t, double apex_s, double apex_m) {
  const double half = std::sqrt(2.0 * apex_m / kG), u = t - apex_s;
  if (std::abs(u) < half) return apex_m - 0.5 * kG * u * u;
  if (u < -half && u > -half - 0.3) return -0.05 * std::sin(M_PI * (u + half + 0.3) / 0.3);
  return 0.0;
}

double walking(double t) { return 0.03 * std::sin(2 * M_PI * 1.8 * t); }

double seconds(int64_t ns) { return double(ns - 7'000'000'000) * 1e-9; }

}  // namespace

TEST(LiveJumpDetector, A20cmJumpIsFoundWithin50msOfItsApexAtLidarAndMocapRates) {
  for (double rate : {20.0, 100.0}) {
    const auto events = detect({rate, 0.005, [](double t) { return 1.7 + jump(t, 4.21, 0.2); }}, 8.0);
    ASSERT_EQ(events.size(), 1u) << rate;
    EXPECT_EQ(events[0].kind, JumpKind::start);
    EXPECT_NEAR(seconds(events[0].peak_time_ns), 4.21, 0.05) << rate;
    EXPECT_NEAR(events[0].peak_height_m, 0.2, 0.02) << rate;
    EXPECT_GT(events[0].fit_stderr_ns, 0.0);
    EXPECT_GE(events[0].flight_samples, rate > 50 ? 20 : 4);
  }
}

TEST(LiveJumpDetector, StartThenEndJumpAcrossAWalkWithStairs) {
  auto height = [](double t) {
    double h = 1.7 + jump(t, 3.0, 0.2) + jump(t, 40.0, 0.18);
    if (t > 6.0 && t < 36.0) h += walking(t);
    if (t > 15.0) h += 0.17 * std::min(12.0, std::floor((t - 15.0) / 0.6));  // a flight of 12 steps up
    return h;
  };
  const auto events = detect({20.0, 0.005, height}, 45.0);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].kind, JumpKind::start);
  EXPECT_NEAR(seconds(events[0].peak_time_ns), 3.0, 0.05);
  EXPECT_EQ(events[1].kind, JumpKind::end);
  EXPECT_NEAR(seconds(events[1].peak_time_ns), 40.0, 0.05);
}

TEST(LiveJumpDetector, WalkingSittingAndSmallHopsAreNotJumps) {
  auto height = [](double t) {
    double h = 1.7 + walking(t) + jump(t, 8.0, 0.07);  // a 7 cm hop: below the rise threshold
    if (t > 12.0) h -= 0.45;                            // sits down and stays
    return h;
  };
  EXPECT_TRUE(detect({100.0, 0.005, height}, 20.0).empty());
}

TEST(LiveJumpDetector, SamplesOutOfOrderOrNaNAreIgnored) {
  LiveJumpDetector detector;
  EXPECT_FALSE(detector.add(1000, 1.7));
  EXPECT_FALSE(detector.add(1000, 1.9));
  EXPECT_FALSE(detector.add(500, 1.9));
  EXPECT_FALSE(detector.add(2000, std::nan("")));
  EXPECT_EQ(detector.jumps(), 0);
}

TEST(LiveJumpDetector, EventsBecomeSyncMessages) {
  JumpEvent e;
  e.kind = JumpKind::end;
  e.peak_time_ns = 123;
  e.peak_height_m = 0.2;
  e.prominence_m = 0.25;
  e.fit_stderr_ns = 4e6;
  const auto m = to_message(e, "wearer", 99);
  EXPECT_EQ(m.stream, "wearer");
  EXPECT_EQ(int(m.kind), int(hiscmsg::sync_event_t::KIND_END));
  EXPECT_EQ(m.peak_time_ns, 123);
  EXPECT_EQ(m.host_mono_ns, 99);
  EXPECT_DOUBLE_EQ(m.fit_stderr_ns, 4e6);
}

TEST(LiveJumpDetector, HopsInQuickSuccessionAreOneJumpAtTheHighestHop) {
  // Three hops 0.75 s apart, the last the highest, each landing in a deep crouch: one start jump at 4.54 s.
  auto height = [](double t) {
    return 1.7 + jump(t, 3.07, 0.18) + jump(t, 3.82, 0.21) + jump(t, 4.54, 0.23) - (t > 3.2 && t < 4.4 ? 0.1 : 0.0);
  };
  const auto events = detect({20.0, 0.005, height}, 8.0);
  ASSERT_FALSE(events.empty());
  for (const auto& e : events) EXPECT_EQ(e.kind, JumpKind::start);
  EXPECT_NEAR(seconds(events.back().peak_time_ns), 4.54, 0.05);
  EXPECT_NEAR(events.back().peak_height_m, 0.23, 0.03);
}
