#include "mocap/pns_text.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <locale.h>
#include <vector>

#include "io/error.hpp"

namespace hisc::mocap {

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }
char lower(char c) { return c >= 'A' && c <= 'Z' ? char(c - 'A' + 'a') : c; }

// Case-insensitive: does [p, end) start with the lower-case word w? Advances p past it when it does.
bool eat(const char*& p, const char* end, const char* w) {
  const size_t n = std::strlen(w);
  if (size_t(end - p) < n) return false;
  for (size_t i = 0; i < n; ++i)
    if (lower(p[i]) != w[i]) return false;
  p += n;
  return true;
}

const char* digits(const char* p, const char* end) {
  while (p < end && is_digit(*p)) ++p;
  return p;
}

float with_sign(float v, bool negative) { return negative ? -v : v; }

float nan_of(bool negative) {
  const uint32_t bits = negative ? 0xFFC00000u : 0x7FC00000u;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

// The nearest float32 of a double, overflowing to infinity as an IEEE conversion does (never undefined behaviour).
float to_float32(double d) {
  const double a = std::fabs(d);
  if (a >= 0x1.ffffffp127) return with_sign(std::numeric_limits<float>::infinity(), d < 0);
  if (a > double(std::numeric_limits<float>::max())) return with_sign(std::numeric_limits<float>::max(), d < 0);
  return static_cast<float>(d);
}

// strtod of the C locale, whatever locale the process has set.
double c_strtod(const std::string& s) {
  static const locale_t c_locale = newlocale(LC_ALL_MASK, "C", locale_t(0));
  return strtod_l(s.c_str(), nullptr, c_locale);
}

std::vector<std::pair<const char*, const char*>> tokens(const char* p, const char* end) {
  std::vector<std::pair<const char*, const char*>> out;
  while (p < end) {
    while (p < end && is_space(*p)) ++p;
    const char* b = p;
    while (p < end && !is_space(*p)) ++p;
    if (p > b) out.emplace_back(b, p);
  }
  return out;
}

}  // namespace

bool looks_like_pns_text(const uint8_t* data, size_t size) {
  const char* p = reinterpret_cast<const char*>(data);
  const char* end = p + size;
  while (p < end && is_space(*p)) ++p;
  return p < end && is_digit(*p);
}

std::optional<float> parse_pns_number(const char* b, const char* end) {
  const char* p = b;
  const bool negative = p < end && *p == '-';
  if (p < end && (*p == '+' || *p == '-')) ++p;
  if (eat(p, end, "nan")) {
    if (p < end && *p == '(') {
      ++p;
      while (p < end && (is_digit(*p) || (lower(*p) >= 'a' && lower(*p) <= 'z') || *p == '_')) ++p;
      if (p == end || *p != ')') return std::nullopt;
      ++p;
    }
    return p == end ? std::optional<float>(nan_of(negative)) : std::nullopt;
  }
  if (eat(p, end, "infinity") || eat(p, end, "inf"))
    return p == end ? std::optional<float>(with_sign(std::numeric_limits<float>::infinity(), negative)) : std::nullopt;
  if (eat(p, end, "1.#")) {  // what Microsoft's C library printed before 2015
    bool inf = false;
    if (eat(p, end, "inf")) inf = true;
    else if (!eat(p, end, "ind") && !eat(p, end, "qnan") && !eat(p, end, "snan")) return std::nullopt;
    if (digits(p, end) != end) return std::nullopt;
    return inf ? with_sign(std::numeric_limits<float>::infinity(), negative) : nan_of(negative);
  }
  const char* q = digits(p, end);
  bool mantissa = q > p;
  if (q < end && *q == '.') {
    const char* r = digits(q + 1, end);
    mantissa = mantissa || r > q + 1;
    q = r;
  }
  if (!mantissa) return std::nullopt;
  if (q < end && (*q == 'e' || *q == 'E')) {
    const char* e = q + 1;
    if (e < end && (*e == '+' || *e == '-')) ++e;
    const char* r = digits(e, end);
    if (r == e) return std::nullopt;
    q = r;
  }
  if (q != end) return std::nullopt;
  return to_float32(c_strtod(std::string(b, end)));
}

PnsReject parse_pns_text(const uint8_t* data, size_t size, PnsPacket& out) {
  const char* begin = reinterpret_cast<const char*>(data);
  const char* end = begin + size;
  const char* term = nullptr;
  for (const char* p = begin; p + 1 < end; ++p)
    if (p[0] == '|' && p[1] == '|') {
      term = p;
      break;
    }
  if (!term) return PnsReject::bad_text;
  for (const char* p = term + 2; p < end; ++p)
    if (!is_space(*p)) return PnsReject::bad_text;
  const auto t = tokens(begin, term);
  if (t.size() < 2) return PnsReject::bad_text;
  const auto [ib, ie] = t[0];
  uint64_t index = 0;
  if (ie - ib > 10 || digits(ib, ie) != ie) return PnsReject::bad_text;
  for (const char* p = ib; p < ie; ++p) index = index * 10 + uint64_t(*p - '0');
  if (index > 0xFFFFFFFFu) return PnsReject::bad_text;
  const auto [nb, ne] = t[1];
  if (ne - nb > 32 || std::memchr(nb, 0, size_t(ne - nb))) return PnsReject::bad_text;
  const size_t count = t.size() - 2;
  if (count == 0 || count > kPnsMaxDataCount) return PnsReject::bad_count;
  std::vector<float> values(count);
  for (size_t i = 0; i < count; ++i) {
    const auto v = parse_pns_number(t[i + 2].first, t[i + 2].second);
    if (!v) return PnsReject::bad_text;
    values[i] = *v;
  }
  out.header = PnsHeader{};
  out.header.form = PnsForm::text;
  out.header.version = {0, 0, 0, 0};
  out.header.data_count = uint32_t(count);
  out.header.avatar_index = uint32_t(index);
  out.header.avatar_name.assign(nb, ne);
  out.values = std::move(values);
  return PnsReject::ok;
}

std::string encode_pns_text(uint32_t avatar_index, const std::string& avatar_name, const float* values, size_t count) {
  const std::string what = "PN text record of '" + avatar_name + "'";
  if (avatar_name.empty() || avatar_name.size() > 32) throw Error(what + ": the name must have 1 to 32 bytes");
  for (char c : avatar_name)
    if (is_space(c) || c == 0) throw Error(what + ": the name must not hold whitespace or NUL");
  if (avatar_name.find("||") != std::string::npos) throw Error(what + ": the name must not hold ||");
  if (count == 0 || count > kPnsMaxDataCount)
    throw Error(what + ": " + std::to_string(count) + " values, not 1 to " + std::to_string(kPnsMaxDataCount));
  std::string s = std::to_string(avatar_index) + " " + avatar_name;
  char buf[64];
  for (size_t i = 0; i < count; ++i) {
    const float v = values[i];
    s += ' ';
    if (std::isnan(v)) {
      s += std::signbit(v) ? "-nan" : "nan";
    } else if (std::isinf(v)) {
      s += v < 0 ? "-inf" : "inf";
    } else {
      const auto r = std::to_chars(buf, buf + sizeof buf, double(v), std::chars_format::fixed, 6);
      s.append(buf, r.ptr);
    }
  }
  s += " ||";
  return s;
}

}  // namespace hisc::mocap
