#pragma once
// The one reader of configuration files: scenario and scene YAML, and the JSON of the `step`
// request, read through one node type with one error format,
//   <source>: key '<key.path>' <problem> (value: <the value as written>).
// A leaf library (yaml-cpp, nlohmann-json): recon's scene files and io's scenarios both use it.
#include <cstddef>
#include <initializer_list>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "stealthcov/fwd.hpp"

namespace YAML {
class Node;
}

namespace stealthcov::io {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One value of a YAML or JSON document, or a missing one. YAML scalars are text that reads as a
// number or a boolean when it spells one; JSON's are typed (a JSON string is never a number).
class ConfigValue {
 public:
  ConfigValue() = default;  // missing
  explicit ConfigValue(const YAML::Node& node);
  explicit ConfigValue(const nlohmann::json& value);  // refers to value, which must outlive this

  bool missing_or_null() const;
  bool is_map() const;
  bool is_sequence() const;
  bool is_scalar() const;
  std::size_t size() const;  // of a sequence or a mapping; 0 otherwise
  ConfigValue operator[](std::size_t index) const;  // missing beyond the end or on a non-sequence
  ConfigValue at(const std::string& key) const;     // missing when absent or on a non-mapping
  // A mapping's entries in order, each key as a value (a YAML key need not be a name).
  std::vector<std::pair<ConfigValue, ConfigValue>> entries() const;

  std::optional<double> number() const;  // may be non-finite (YAML's .nan, .inf)
  std::optional<bool> boolean() const;
  std::optional<std::string> text() const;
  std::string describe() const;  // in flow form for messages; "null" when missing

  static ConfigValue name(const std::string& text);  // a scalar holding text, e.g. a JSON object's key

  class Node;

 private:
  explicit ConfigValue(std::shared_ptr<const Node> node);

  std::shared_ptr<const Node> node_;
};

// Reads a YAML file; a file that cannot be opened or parsed is a ConfigError naming it.
YAML::Node read_yaml_file(const std::string& path);
ConfigValue load_yaml_file(const std::string& path);

struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;

  bool contains(double v) const { return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi); }
  std::string text() const;  // "(0, inf)", "[0, 1]"
};
inline constexpr Range kPositive{0.0, std::numeric_limits<double>::infinity(), true, true};
inline constexpr Range kNonNegative{0.0, std::numeric_limits<double>::infinity(), false, true};
inline constexpr Range kAnyNumber{-std::numeric_limits<double>::infinity(),
                                  std::numeric_limits<double>::infinity(), true, true};

// The names of an enum's values, as they are written in files.
template <typename Enum>
using Names = std::map<std::string, Enum>;

template <typename Enum>
std::string join_names(const Names<Enum>& names) {
  std::string joined;
  for (const auto& entry : names) joined += (joined.empty() ? "" : ", ") + entry.first;
  return joined;
}

// The name a value has ("unknown" for a value the names leave out).
template <typename Enum>
const char* name_of(const Names<Enum>& names, Enum value) {
  for (const auto& [name, entry] : names) {
    if (entry == value) return name.c_str();
  }
  return "unknown";
}

// A fallback of std::nullopt makes a key required.
inline constexpr std::nullopt_t kRequired = std::nullopt;

// One mapping of a document. Every read remembers its key, so that finish() can report any other
// key as unknown; every failure names the source, the key path and the value.
class ConfigSection {
 public:
  ConfigSection(ConfigValue node, std::string path, const std::string& source);

  bool has(const std::string& key) const;
  ConfigSection section(const std::string& key);
  ConfigValue get(const std::string& key);  // the raw value, marking the key as read

  double number(const std::string& key, std::optional<double> fallback, Range range = kAnyNumber);
  int integer(const std::string& key, std::optional<int> fallback, int lo, int hi);
  bool boolean(const std::string& key, std::optional<bool> fallback);
  std::string text(const std::string& key, const std::optional<std::string>& fallback);
  template <typename Enum>
  Enum choice(const std::string& key, std::optional<Enum> fallback, const Names<Enum>& names);
  // A non-empty list of names; empty when the key is absent.
  template <typename Enum>
  std::vector<Enum> choices(const std::string& key, const Names<Enum>& names);
  // A list of `length` numbers, each in range.
  Vector numbers(const std::string& key, Index length, const std::optional<Vector>& fallback,
                 Range range = kAnyNumber);
  // A non-empty list of any length of numbers, each in range (and whole when integers is set);
  // empty when the key is absent.
  std::vector<double> list(const std::string& key, Range range, bool integers = false);
  // A list of at least min_rows rows of row_length numbers; empty when the key is absent.
  std::vector<Vector> rows(const std::string& key, Index row_length, std::size_t min_rows);
  // A non-empty list of mappings; empty when the key is absent.
  std::vector<ConfigSection> sections(const std::string& key);
  // A mapping's entries by name, each a section (a scene's materials).
  std::vector<std::pair<std::string, ConfigSection>> named_sections(const std::string& key);

  // Reports a key present in the document that no one read.
  void finish() const;
  // Reports a key other than these at once, before any value is read (a misspelt required key
  // is then reported as the misspelling, not as missing).
  void allow_only(std::initializer_list<const char*> keys);

  const std::string& path() const { return path_; }
  std::string key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  [[noreturn]] void fail(const std::string& key, const std::string& problem);
  [[noreturn]] void fail_at(const std::string& key_path, const std::string& problem, const ConfigValue& value) const;

 private:
  bool present() const { return node_.is_map(); }
  double finite_number(const ConfigValue& value, const std::string& path) const;
  Vector number_list(const ConfigValue& value, const std::string& path, Index length, Range range) const;
  template <typename Enum>
  std::optional<Enum> lookup(const ConfigValue& value, const Names<Enum>& names) const {
    const std::optional<std::string> name = value.text();
    if (!name) return std::nullopt;
    const auto found = names.find(*name);
    if (found == names.end()) return std::nullopt;
    return found->second;
  }

  ConfigValue node_;
  std::string path_;
  std::string source_;
  std::set<std::string> known_;
};

template <typename Enum>
Enum ConfigSection::choice(const std::string& key, std::optional<Enum> fallback, const Names<Enum>& names) {
  const ConfigValue value = get(key);
  if (value.missing_or_null()) {
    if (!fallback) fail_at(key_path(key), "is required: one of " + join_names(names), value);
    return *fallback;
  }
  if (const std::optional<Enum> found = lookup(value, names)) return *found;
  fail_at(key_path(key), "must be one of " + join_names(names), value);
}

template <typename Enum>
std::vector<Enum> ConfigSection::choices(const std::string& key, const Names<Enum>& names) {
  const ConfigValue value = get(key);
  std::vector<Enum> result;
  if (value.missing_or_null()) return result;
  if (!value.is_sequence() || value.size() == 0) {
    fail_at(key_path(key), "must be a non-empty list of " + join_names(names), value);
  }
  for (std::size_t k = 0; k < value.size(); ++k) {
    const std::optional<Enum> found = lookup(value[k], names);
    if (!found) fail_at(key_path(key) + "[" + std::to_string(k) + "]", "must be one of " + join_names(names), value[k]);
    result.push_back(*found);
  }
  return result;
}

}  // namespace stealthcov::io
