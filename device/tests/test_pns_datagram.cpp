// PN Studio / Axis Studio datagrams: every shared vector decodes to its expected values, encodings reproduce the
// vectors' bytes, the frame view reads the real Axis frame, and no input makes the decoder fail.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "io/error.hpp"
#include "mocap/pns_assembler.hpp"
#include "mocap/pns_encode.hpp"
#include "mocap/pns_frame.hpp"
#include "mocap/pns_text.hpp"

using namespace hisc;
using namespace hisc::mocap;
using nlohmann::json;

namespace {

using Bytes = std::vector<uint8_t>;

const json& vectors() {
  static const json j = [] {
    std::ifstream f(HISC_SOURCE_DIR "/common/vectors/pnstudio/datagrams.json");
    return json::parse(f);
  }();
  return j;
}

const json& vector_case(const std::string& name) {
  for (const json& c : vectors()["cases"])
    if (c["name"] == name) return c;
  throw std::runtime_error("no vector " + name);
}

Bytes unhex(const std::string& h) {
  Bytes out(h.size() / 2);
  for (size_t i = 0; i < out.size(); ++i) out[i] = uint8_t(std::stoul(h.substr(2 * i, 2), nullptr, 16));
  return out;
}

Bytes bytes_of(const std::vector<float>& v) {
  Bytes out(4 * v.size());
  std::memcpy(out.data(), v.data(), out.size());
  return out;
}

std::string result_name(const PnsResult& r) {
  if (r.status == PnsStatus::frame) return "frame";
  if (r.status == PnsStatus::pending) return "pending";
  return name(r.reason);
}

void expect_frame(const PnsPacket& p, const json& want, const std::string& where) {
  const PnsHeader& h = p.header;
  EXPECT_EQ(name(h.form), want["form"].get<std::string>()) << where;
  if (want["version"].is_null()) {
    EXPECT_EQ(h.form, PnsForm::text) << where;
  } else {
    const auto v = want["version"].get<std::vector<int>>();
    EXPECT_EQ(h.version, (PnsVersion{uint8_t(v[0]), uint8_t(v[1]), uint8_t(v[2]), uint8_t(v[3])})) << where;
  }
  EXPECT_EQ(h.data_count, want["data_count"].get<uint32_t>()) << where;
  for (const auto& [key, got] : {std::pair{"with_displacement", h.with_displacement},
                                 std::pair{"with_reference", h.with_reference}}) {
    if (want[key].is_null()) EXPECT_FALSE(got.has_value()) << where << " " << key;
    else EXPECT_EQ(got, std::optional<bool>(want[key].get<bool>())) << where << " " << key;
  }
  EXPECT_EQ(h.avatar_index, want["avatar_index"].get<uint32_t>()) << where;
  EXPECT_EQ(h.avatar_name, want["avatar_name"].get<std::string>()) << where;
  EXPECT_EQ(h.frame_index, want["frame_index"].is_null() ? -1 : want["frame_index"].get<int64_t>()) << where;
  EXPECT_EQ(bytes_of(p.values), unhex(want["values_hex"])) << where;
}

TEST(PnsVectors, EveryCaseDecodesAsExpected) {
  ASSERT_GE(vectors()["cases"].size(), 40u);
  EXPECT_EQ(vectors()["max_data_count"].get<uint32_t>(), kPnsMaxDataCount);
  EXPECT_EQ(vectors()["split_first_size"].get<size_t>(), kPnsSplitFirstSize);
  for (const json& c : vectors()["cases"]) {
    const std::string where = c["name"];
    PnsAssembler a;
    size_t frames = 0;
    for (size_t i = 0; i < c["datagrams"].size(); ++i) {
      const Bytes d = unhex(c["datagrams"][i]);
      const PnsResult r = a.add(d.data(), d.size());
      EXPECT_EQ(result_name(r), c["results"][i].get<std::string>()) << where << " datagram " << i;
      if (r.status == PnsStatus::frame && frames < c["frames"].size())
        expect_frame(a.frame(), c["frames"][frames++], where);
    }
    EXPECT_EQ(frames, c["frames"].size()) << where;
    EXPECT_EQ(a.frames(), c["frames"].size()) << where;
    for (size_t r = 1; r < kPnsRejectReasons; ++r) {
      const std::string reason = name(PnsReject(r));
      EXPECT_EQ(a.rejects()[r], c["rejects"].value(reason, uint64_t(0))) << where << " " << reason;
    }
  }
}

// A whole single datagram gives the same as through the assembler; a first part alone is truncated.
TEST(PnsVectors, ParseOfOneDatagramAgreesWithTheAssembler) {
  for (const json& c : vectors()["cases"]) {
    if (c["datagrams"].size() != 1) continue;
    const Bytes d = unhex(c["datagrams"][0]);
    PnsPacket p;
    const PnsReject r = parse_pns_datagram(d.data(), d.size(), p);
    const std::string want = c["results"][0];
    EXPECT_EQ(r == PnsReject::ok ? "frame" : name(r), want) << c["name"];
    if (r == PnsReject::ok) expect_frame(p, c["frames"][0], c["name"]);
  }
  const json& split = vector_case("real_frame0_split");
  const Bytes first = unhex(split["datagrams"][0]);
  PnsPacket p;
  EXPECT_EQ(parse_pns_datagram(first.data(), first.size(), p), PnsReject::truncated);
  PnsHeader h;
  ASSERT_EQ(read_pns_header(first.data(), first.size(), h), PnsReject::ok);
  EXPECT_EQ(h.avatar_name, "Avatar00");
  EXPECT_EQ(h.frame_index, 0);
  EXPECT_EQ(h.data_count, 354u);
  const Bytes second = unhex(split["datagrams"][1]);
  EXPECT_EQ(read_pns_header(second.data(), second.size(), h), PnsReject::bad_token);  // a continuation
}

std::vector<PnsPacket> decoded_all(const std::string& case_name) {
  PnsAssembler a;
  std::vector<PnsPacket> out;
  for (const json& d : vector_case(case_name)["datagrams"]) {
    const Bytes b = unhex(d);
    if (a.add(b.data(), b.size()).status == PnsStatus::frame) out.push_back(a.frame());
  }
  return out;
}

PnsPacket decoded(const std::string& case_name) { return decoded_all(case_name).at(0); }

// Every binary case without rejects: the frames encoded again are the datagrams' bytes, end to end.
TEST(PnsEncode, BinaryFramesReproduceTheVectorBytes) {
  size_t checked = 0;
  for (const json& c : vectors()["cases"]) {
    if (c["frames"].empty() || !c["rejects"].empty() || c["name"] == "utf8_name_junk_after_nul") continue;
    if (c["frames"][0]["form"] == "text") continue;
    Bytes all, again;
    for (const json& d : c["datagrams"]) {
      const Bytes b = unhex(d);
      all.insert(all.end(), b.begin(), b.end());
    }
    for (const PnsPacket& p : decoded_all(c["name"])) {
      const Bytes e = encode_pns_binary(p);
      again.insert(again.end(), e.begin(), e.end());
    }
    EXPECT_EQ(again, all) << c["name"];
    ++checked;
  }
  EXPECT_GE(checked, 12u);
  const json& split = vector_case("real_frame0_split");
  const auto parts = split_pns_datagram(encode_pns_binary(decoded("real_frame0_split")));
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_EQ(parts[0], unhex(split["datagrams"][0]));
  EXPECT_EQ(parts[1], unhex(split["datagrams"][1]));
  const json& legacy = vector_case("legacy_no_disp_reference_split");
  const auto pieces = split_pns_datagram(encode_pns_binary(decoded("legacy_no_disp_reference_split")), 100);
  ASSERT_EQ(pieces.size(), legacy["datagrams"].size());
  for (size_t i = 0; i < pieces.size(); ++i) EXPECT_EQ(pieces[i], unhex(legacy["datagrams"][i])) << i;
}

TEST(PnsEncode, TextFormReproducesTheRealFrame) {
  const Bytes want = unhex(vector_case("text_real_frame0")["datagrams"][0]);
  const PnsPacket p = decoded("text_real_frame0");
  const std::string s = encode_pns_text(p.header.avatar_index, p.header.avatar_name, p.values.data(), p.values.size());
  EXPECT_EQ(Bytes(s.begin(), s.end()), want);
  // And the text of the binary frame's floats is the same text: the file's own 6-decimal tokens.
  const PnsPacket b = decoded("real_frame0_disp");
  EXPECT_EQ(encode_pns_text(0, "Avatar00", b.values.data(), b.values.size()), s);
}

TEST(PnsEncode, TextSpellsNonFiniteValues) {
  const float v[] = {std::nanf(""), -std::nanf(""), INFINITY, -INFINITY, -0.0f, 1e-7f, 3.4028235e38f};
  const std::string s = encode_pns_text(2, "B", v, 7);
  EXPECT_EQ(s, "2 B nan -nan inf -inf -0.000000 0.000000 340282346638528859811704183484516925440.000000 ||");
  PnsPacket p;
  ASSERT_EQ(parse_pns_text(reinterpret_cast<const uint8_t*>(s.data()), s.size(), p), PnsReject::ok);
  EXPECT_TRUE(std::isnan(p.values[0]) && !std::signbit(p.values[0]));
  EXPECT_TRUE(std::isnan(p.values[1]) && std::signbit(p.values[1]));
  EXPECT_EQ(p.values[6], 3.4028235e38f);
}

TEST(PnsEncode, RefusesWhatTheFormsCannotCarry) {
  PnsPacket p;
  p.header.avatar_name = "A";
  p.header.frame_index = 0;
  EXPECT_THROW(encode_pns_binary(p), Error);  // no values
  p.values = {1.0f};
  EXPECT_NO_THROW(encode_pns_binary(p));
  p.header.avatar_name = std::string(33, 'N');
  EXPECT_THROW(encode_pns_binary(p), Error);
  p.header.avatar_name = "A";
  p.header.frame_index = -1;
  EXPECT_THROW(encode_pns_binary(p), Error);
  p.header.form = PnsForm::binary_legacy;
  EXPECT_THROW(encode_pns_binary(p), Error);  // version 1.1 selects the current layout
  p.header.version = {1, 0, 0, 3};
  EXPECT_NO_THROW(encode_pns_binary(p));
  p.header.form = PnsForm::text;
  EXPECT_THROW(encode_pns_binary(p), Error);
  const float v = 1.0f;
  EXPECT_THROW(encode_pns_text(0, "two words", &v, 1), Error);
  EXPECT_THROW(encode_pns_text(0, "a||b", &v, 1), Error);
  EXPECT_THROW(encode_pns_text(0, "", &v, 1), Error);
  EXPECT_THROW(encode_pns_text(0, "A", &v, 0), Error);
  EXPECT_THROW(split_pns_datagram(Bytes(100), 63), Error);
  try {
    encode_pns_text(0, "two words", &v, 1);
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "PN text record of 'two words': the name must not hold whitespace or NUL");
  }
}

TEST(PnsFrameView, ReadsTheRealAxisFrame) {
  const PnsPacket disp = decoded("real_frame0_disp");
  const auto f = PnsFrame::of(disp, {59, true, false});
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->hips_height_m(), 1.08673515, 1e-7);
  EXPECT_EQ(f->root_position_cm(), Eigen::Vector3f(-8.964398f, 108.673515f, 16.348038f));
  EXPECT_EQ(f->rotation_deg(0), Eigen::Vector3f(-10.676419f, -5.120858f, -1.091372f));
  EXPECT_EQ(*f->position_cm(1), Eigen::Vector3f(-10.860780f, -1.859953f, -0.046835f));
  EXPECT_EQ(f->rotation_deg(1), Eigen::Vector3f(4.830763f, 0.898616f, -0.442021f));
  EXPECT_FALSE(f->reference());
  EXPECT_THROW(f->rotation_deg(59), std::out_of_range);

  const PnsPacket nod = decoded("real_frame0_no_disp");
  const auto g = PnsFrame::of(nod, {59, false, false});
  ASSERT_TRUE(g);
  EXPECT_EQ(g->root_position_cm(), f->root_position_cm());
  for (int j = 0; j < 59; ++j) EXPECT_EQ(g->rotation_deg(j), f->rotation_deg(j)) << j;
  EXPECT_FALSE(g->position_cm(1));

  const PnsPacket ref = decoded("real_frame0_no_disp_reference");
  const auto r = PnsFrame::of(ref, {59, false, true});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->root_position_cm(), f->root_position_cm());
  EXPECT_EQ(r->rotation_deg(58), f->rotation_deg(58));
  EXPECT_EQ((*r->reference())[0], 12.5f);
  EXPECT_EQ((*r->reference())[3], 90.0f);
  EXPECT_NEAR(r->hips_height_m(), 1.08673515, 1e-7);  // the reference turns about Y only
}

// With a reference bone the hips are its child: their world height takes its position and rotation.
TEST(PnsFrameView, HipsHeightThroughTheReference) {
  PnsPacket p;
  p.header.data_count = 12;
  p.values = {0, 10, 0, 0, 90, 0, /* hips */ 3, 100, 20, 0, 0, 0};
  PnsSkeleton s{1, true, true};
  const auto f = PnsFrame::of(p, s);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->hips_height_m(), (10.0 - 20.0) / 100.0, 1e-12);  // Rx(90) takes z to y
  p.values[4] = 0;
  p.values[3] = 90;  // about Y: the height stays
  EXPECT_NEAR(PnsFrame::of(p, s)->hips_height_m(), 1.10, 1e-12);
  s.rotation_order = {'X', 'Y', 'Z'};
  EXPECT_NEAR(PnsFrame::of(p, s)->hips_height_m(), (10.0 - 20.0) / 100.0, 1e-12);  // now the 90 turns about X
}

TEST(PnsFrameView, RefusesFramesThatDoNotFit) {
  const PnsPacket disp = decoded("real_frame0_disp");
  EXPECT_FALSE(PnsFrame::of(disp, {59, false, false}));  // the header says with displacement
  EXPECT_FALSE(PnsFrame::of(disp, {58, true, false}));
  EXPECT_FALSE(PnsFrame::of(disp, {0, true, false}));
  EXPECT_EQ((PnsSkeleton{59, true, false}).value_count(), 354u);
  EXPECT_EQ((PnsSkeleton{59, false, false}).value_count(), 180u);
  EXPECT_EQ((PnsSkeleton{59, true, true}).value_count(), 360u);
  // The text form has no flags: the skeleton alone decides.
  const PnsPacket text = decoded("text_real_frame0");
  EXPECT_TRUE(PnsFrame::of(text, {59, true, false}));
  EXPECT_FALSE(PnsFrame::of(text, {59, true, true}));
}

// Random bytes and random damage to every vector: always a counted result, never a crash or an exception.
TEST(PnsRobustness, DamagedDatagramsAreCountedNeverFatal) {
  std::mt19937 rng(7);
  PnsAssembler a;
  uint64_t calls = 0;
  for (const json& c : vectors()["cases"])
    for (const json& h : c["datagrams"]) {
      const Bytes d = unhex(h);
      for (int k = 0; k < 40; ++k) {
        Bytes m = d;
        const int op = int(rng() % 3);
        if (op == 0 && !m.empty()) m[rng() % m.size()] ^= uint8_t(1u << (rng() % 8));
        if (op == 1) m.resize(m.empty() ? 0 : rng() % m.size());
        if (op == 2) m.push_back(uint8_t(rng()));
        PnsPacket p;
        PnsHeader hd;
        EXPECT_NO_THROW(parse_pns_datagram(m.data(), m.size(), p));
        EXPECT_NO_THROW(read_pns_header(m.data(), m.size(), hd));
        EXPECT_NO_THROW(a.add(m.data(), m.size()));
        ++calls;
      }
    }
  uint64_t counted = a.frames() + (a.pending() ? 1 : 0);
  for (uint64_t n : a.rejects()) counted += n;
  EXPECT_GE(counted, calls / 2);  // pending datagrams are counted when their frame ends
}

}  // namespace
