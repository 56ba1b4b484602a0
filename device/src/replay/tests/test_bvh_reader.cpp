// The BVH reader: channel values of every frame as float(double(text)), and one clear line for a malformed file.
#include <gtest/gtest.h>

#include "io/error.hpp"
#include "replay/bvh_reader.hpp"

using namespace hisc;
using namespace hisc::replay;

namespace {

const char* kTwoJoints =
    "HIERARCHY\n"
    "ROOT Hips\n{\n    OFFSET 0.000 100.000 0.000\n"
    "    CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\n"
    "    JOINT Spine\n    {\n        OFFSET 0 10 0\n"
    "        CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\n"
    "        End Site\n        {\n            OFFSET 0 5 0\n        }\n    }\n}\n"
    "MOTION\nFrames: 2\nFrame Time: 0.01\n"
    "1.5 100.25 -3.000001 10 20 30 0 10 0 0.1 0.2 0.3 \n"
    "1.6 100.5 -3 11 21 31 0 10 0 -0.1 -0.2 -0.3\n";

std::string error_of(const std::string& text) {
  try {
    parse_bvh(text, "walk.bvh");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  s.replace(s.find(from), from.size(), to);
  return s;
}

}  // namespace

TEST(BvhReader, ReadsHierarchyAndMotion) {
  const BvhMotion m = parse_bvh(kTwoJoints, "walk.bvh");
  EXPECT_EQ(m.joints, (std::vector<std::string>{"Hips", "Spine"}));
  EXPECT_EQ(m.channels, 12u);
  EXPECT_EQ(m.frames, 2u);
  EXPECT_DOUBLE_EQ(m.frame_time_s, 0.01);
  EXPECT_TRUE(m.with_displacement());
  ASSERT_EQ(m.values.size(), 24u);
  EXPECT_EQ(m.frame(0)[2], float(-3.000001));
  EXPECT_EQ(m.frame(1)[1], 100.5f);
  EXPECT_EQ(m.frame(1)[11], float(-0.3));
}

TEST(BvhReader, RotationOnlyJointsAreNotDisplacement) {
  const BvhMotion m = parse_bvh(
      replaced(replaced(replaced(kTwoJoints, "        CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation",
                        "        CHANNELS 3 Yrotation Xrotation Zrotation"),
               "0 10 0 0.1 0.2 0.3 ", "0.1 0.2 0.3"), "0 10 0 -0.1", "-0.1"),
      "walk.bvh");
  EXPECT_FALSE(m.with_displacement());
  EXPECT_EQ(m.channels, 9u);
}

TEST(BvhReader, MalformedFilesNameFileAndLine) {
  EXPECT_EQ(error_of("HIERARCHY\nROOT a\n{\n}\n"), "walk.bvh: line 4: no MOTION section");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "Frames: 2", "Frames: 3")),
            "walk.bvh: line 20: 'Frames: 3' (line 17) but 2 frame lines");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "100.25", "1OO")), "walk.bvh: line 19: '1OO' is not a number");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "0.1 0.2 0.3 \n", "0.1 0.2\n")),
            "walk.bvh: line 19: 11 values, the hierarchy has 12 channels");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "Frame Time: 0.01", "Frame Time: 0")),
            "walk.bvh: line 18: 'Frame Time:' needs one positive number of seconds");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "Zrotation\n    JOINT", "Wrotation\n    JOINT")),
            "walk.bvh: line 5: joint 'Hips': unknown channel 'Wrotation'");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "OFFSET 0 10 0", "OFFSET 0 ten 0")),
            "walk.bvh: line 8: OFFSET: 'ten' is not a number");
  EXPECT_EQ(error_of(replaced(kTwoJoints, "    }\n}\nMOTION", "    }\nMOTION")),
            "walk.bvh: line 14: joint 'Hips' (line 2) is not closed");
  EXPECT_EQ(error_of("HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.01\n"), "walk.bvh: line 2: the hierarchy has no ROOT");
}

TEST(BvhReader, MissingFileIsOneLine) {
  try {
    read_bvh("/nonexistent/walk.bvh");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/walk.bvh: cannot be read");
  }
}
