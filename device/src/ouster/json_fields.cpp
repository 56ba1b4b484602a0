#include "ouster/json_fields.hpp"

#include <climits>

#include <cmath>
#include <cstdlib>

#include "io/error.hpp"

namespace hisc::ouster {

Fields::Fields(const std::string& source, const Json* section, std::string prefix)
    : source_(source), section_(section && section->is_object() ? section : nullptr), prefix_(std::move(prefix)) {}

const Json* Fields::find(const std::string& key) const {
  if (!section_) return nullptr;
  const auto it = section_->find(key);
  if (it == section_->end() || it->is_null()) return nullptr;
  return &*it;
}

void Fields::fail(const std::string& key, const std::string& what) const {
  throw Error(source_ + ": " + path(key) + ": " + what);
}

std::optional<long long> Fields::integer(const std::string& key) const {
  const Json* v = find(key);
  if (!v) return std::nullopt;
  if (v->is_number_unsigned() && v->get<unsigned long long>() > (unsigned long long)LLONG_MAX)
    fail(key, "out of range");
  if (v->is_number_integer()) return v->get<long long>();
  // A writer may print an integer as 10.0; anything with a fraction is wrong.
  if (v->is_number_float()) {
    const double d = v->get<double>();
    if (std::floor(d) != d) fail(key, "not an integer");
    if (std::fabs(d) > 9.0e15) fail(key, "out of range");  // beyond that a double no longer counts by ones
    return (long long)d;
  }
  fail(key, "not an integer");
}

std::optional<double> Fields::number(const std::string& key) const {
  const Json* v = find(key);
  if (!v) return std::nullopt;
  if (!v->is_number() || !std::isfinite(v->get<double>())) fail(key, "not a number");
  return v->get<double>();
}

std::optional<std::string> Fields::text(const std::string& key) const {
  const Json* v = find(key);
  if (!v) return std::nullopt;
  if (!v->is_string()) fail(key, "not a string");
  return v->get<std::string>();
}

std::optional<std::vector<double>> Fields::numbers(const std::string& key) const {
  const Json* v = find(key);
  if (!v) return std::nullopt;
  if (!v->is_array()) fail(key, "not a list of numbers");
  std::vector<double> out;
  for (const auto& x : *v) {
    if (!x.is_number() || !std::isfinite(x.get<double>())) fail(key, "not a list of numbers");
    out.push_back(x.get<double>());
  }
  return out;
}

std::optional<uint64_t> Fields::leading_digits(const std::string& key) const {
  const Json* v = find(key);
  if (!v) return std::nullopt;
  if (v->is_number_unsigned() || v->is_number_integer()) return v->get<uint64_t>();
  if (!v->is_string()) fail(key, "not a serial number");
  return std::strtoull(v->get<std::string>().c_str(), nullptr, 10);
}

long long Fields::required_integer(const std::string& key) const {
  const auto v = integer(key);
  if (!v) fail(key, "missing");
  return *v;
}

long long Fields::positive_integer(const std::string& key, std::optional<long long> fallback) const {
  const auto v = integer(key);
  if (!v && !fallback) fail(key, "missing");
  const long long x = v ? *v : *fallback;
  if (x <= 0) fail(key, "must be positive, is " + std::to_string(x));
  return x;
}

}  // namespace hisc::ouster
