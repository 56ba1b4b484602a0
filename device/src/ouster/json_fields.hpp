#pragma once
// Typed look-ups in one metadata section that name the field in their one-line errors.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace hisc::ouster {

using Json = nlohmann::json;

class Fields {
 public:
  // `section` may be null or not an object: every key then reads as absent.
  Fields(const std::string& source, const Json* section, std::string prefix);

  const Json* find(const std::string& key) const;  // null when absent or JSON null
  std::string path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;

  std::optional<long long> integer(const std::string& key) const;
  std::optional<double> number(const std::string& key) const;
  std::optional<std::string> text(const std::string& key) const;
  std::optional<std::vector<double>> numbers(const std::string& key) const;
  std::optional<uint64_t> leading_digits(const std::string& key) const;  // "12ab" -> 12, like strtoull

  long long required_integer(const std::string& key) const;
  long long positive_integer(const std::string& key, std::optional<long long> fallback = std::nullopt) const;

 private:
  std::string source_;
  const Json* section_;
  std::string prefix_;
};

}  // namespace hisc::ouster
