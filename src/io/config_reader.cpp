#include "stealthcov/io/config_reader.hpp"

#include <cmath>
#include <sstream>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

namespace stealthcov::io {

// A node of either document kind.
class ConfigValue::Node {
 public:
  virtual ~Node() = default;
  virtual bool is_null() const = 0;
  virtual bool is_map() const = 0;
  virtual bool is_sequence() const = 0;
  virtual bool is_scalar() const = 0;
  virtual std::size_t size() const = 0;
  virtual ConfigValue element(std::size_t index) const = 0;
  virtual ConfigValue member(const std::string& key) const = 0;
  virtual std::vector<std::pair<ConfigValue, ConfigValue>> entries() const = 0;
  virtual std::optional<double> number() const = 0;
  virtual std::optional<bool> boolean() const = 0;
  virtual std::optional<std::string> text() const = 0;
  virtual std::string describe() const = 0;
};

namespace {

class YamlNode final : public ConfigValue::Node {
 public:
  explicit YamlNode(YAML::Node node) : node_(std::move(node)) {}
  bool is_null() const override { return node_.IsNull(); }
  bool is_map() const override { return node_.IsMap(); }
  bool is_sequence() const override { return node_.IsSequence(); }
  bool is_scalar() const override { return node_.IsScalar(); }
  std::size_t size() const override { return is_map() || is_sequence() ? node_.size() : 0; }
  ConfigValue element(std::size_t index) const override {
    return is_sequence() && index < node_.size() ? ConfigValue(node_[index]) : ConfigValue();
  }
  ConfigValue member(const std::string& key) const override {
    if (!is_map()) return {};
    const YAML::Node value = node_[key];
    return value.IsDefined() ? ConfigValue(value) : ConfigValue();
  }
  std::vector<std::pair<ConfigValue, ConfigValue>> entries() const override {
    std::vector<std::pair<ConfigValue, ConfigValue>> result;
    if (!is_map()) return result;
    for (const auto& entry : node_) result.emplace_back(ConfigValue(entry.first), ConfigValue(entry.second));
    return result;
  }
  std::optional<double> number() const override {
    double value = 0.0;
    if (!is_scalar() || !YAML::convert<double>::decode(node_, value)) return std::nullopt;
    return value;
  }
  std::optional<bool> boolean() const override {
    bool value = false;
    if (!is_scalar() || !YAML::convert<bool>::decode(node_, value)) return std::nullopt;
    return value;
  }
  std::optional<std::string> text() const override {
    if (!is_scalar()) return std::nullopt;
    return node_.Scalar();
  }
  std::string describe() const override {
    if (is_null()) return "null";
    YAML::Emitter emitter;
    emitter.SetSeqFormat(YAML::Flow);
    emitter.SetMapFormat(YAML::Flow);
    emitter << node_;
    return emitter.c_str();
  }

 private:
  YAML::Node node_;
};

// A JSON object's key: always a name.
class NameNode final : public ConfigValue::Node {
 public:
  explicit NameNode(std::string name) : name_(std::move(name)) {}
  bool is_null() const override { return false; }
  bool is_map() const override { return false; }
  bool is_sequence() const override { return false; }
  bool is_scalar() const override { return true; }
  std::size_t size() const override { return 0; }
  ConfigValue element(std::size_t) const override { return {}; }
  ConfigValue member(const std::string&) const override { return {}; }
  std::vector<std::pair<ConfigValue, ConfigValue>> entries() const override { return {}; }
  std::optional<double> number() const override { return std::nullopt; }
  std::optional<bool> boolean() const override { return std::nullopt; }
  std::optional<std::string> text() const override { return name_; }
  std::string describe() const override { return name_; }

 private:
  std::string name_;
};

class JsonNode final : public ConfigValue::Node {
 public:
  explicit JsonNode(const nlohmann::json& value) : value_(value) {}
  bool is_null() const override { return value_.is_null(); }
  bool is_map() const override { return value_.is_object(); }
  bool is_sequence() const override { return value_.is_array(); }
  bool is_scalar() const override { return value_.is_primitive() && !value_.is_null(); }
  std::size_t size() const override { return is_map() || is_sequence() ? value_.size() : 0; }
  ConfigValue element(std::size_t index) const override {
    return is_sequence() && index < value_.size() ? ConfigValue(value_[index]) : ConfigValue();
  }
  ConfigValue member(const std::string& key) const override {
    if (!is_map()) return {};
    const auto found = value_.find(key);
    return found == value_.end() ? ConfigValue() : ConfigValue(*found);
  }
  std::vector<std::pair<ConfigValue, ConfigValue>> entries() const override {
    std::vector<std::pair<ConfigValue, ConfigValue>> result;
    if (!is_map()) return result;
    for (const auto& [key, item] : value_.items()) {
      result.emplace_back(ConfigValue::name(key), ConfigValue(item));
    }
    return result;
  }
  std::optional<double> number() const override {
    if (!value_.is_number()) return std::nullopt;
    return value_.get<double>();
  }
  std::optional<bool> boolean() const override {
    if (!value_.is_boolean()) return std::nullopt;
    return value_.get<bool>();
  }
  std::optional<std::string> text() const override {
    if (!value_.is_string()) return std::nullopt;
    return value_.get<std::string>();
  }
  std::string describe() const override { return value_.dump(); }

 private:
  const nlohmann::json& value_;
};

}  // namespace

ConfigValue::ConfigValue(const YAML::Node& node) : node_(std::make_shared<YamlNode>(node)) {}
ConfigValue::ConfigValue(const nlohmann::json& value) : node_(std::make_shared<JsonNode>(value)) {}
ConfigValue::ConfigValue(std::shared_ptr<const Node> node) : node_(std::move(node)) {}
ConfigValue ConfigValue::name(const std::string& text) { return ConfigValue(std::make_shared<NameNode>(text)); }

bool ConfigValue::missing_or_null() const { return !node_ || node_->is_null(); }
bool ConfigValue::is_map() const { return node_ && node_->is_map(); }
bool ConfigValue::is_sequence() const { return node_ && node_->is_sequence(); }
bool ConfigValue::is_scalar() const { return node_ && node_->is_scalar(); }
std::size_t ConfigValue::size() const { return node_ ? node_->size() : 0; }
ConfigValue ConfigValue::operator[](std::size_t index) const { return node_ ? node_->element(index) : ConfigValue(); }
ConfigValue ConfigValue::at(const std::string& key) const { return node_ ? node_->member(key) : ConfigValue(); }
std::vector<std::pair<ConfigValue, ConfigValue>> ConfigValue::entries() const {
  return node_ ? node_->entries() : std::vector<std::pair<ConfigValue, ConfigValue>>{};
}
std::optional<double> ConfigValue::number() const { return node_ ? node_->number() : std::nullopt; }
std::optional<bool> ConfigValue::boolean() const { return node_ ? node_->boolean() : std::nullopt; }
std::optional<std::string> ConfigValue::text() const { return node_ ? node_->text() : std::nullopt; }
std::string ConfigValue::describe() const { return node_ ? node_->describe() : "null"; }

ConfigValue load_yaml_file(const std::string& path) { return ConfigValue(read_yaml_file(path)); }

YAML::Node read_yaml_file(const std::string& path) {
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot open the file");
  } catch (const YAML::Exception& error) {
    throw ConfigError(path + ": not valid YAML: " + error.what());
  }
}

std::string Range::text() const {
  std::ostringstream out;
  out << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
  return out.str();
}

ConfigSection::ConfigSection(ConfigValue node, std::string path, const std::string& source)
    : node_(std::move(node)), path_(std::move(path)), source_(source) {
  if (!node_.missing_or_null() && !node_.is_map()) fail_at(path_.empty() ? "(top level)" : path_, "must be a mapping", node_);
}

bool ConfigSection::has(const std::string& key) const { return !node_.at(key).missing_or_null(); }

ConfigSection ConfigSection::section(const std::string& key) { return ConfigSection(get(key), key_path(key), source_); }

ConfigValue ConfigSection::get(const std::string& key) {
  known_.insert(key);
  return node_.at(key);
}

double ConfigSection::number(const std::string& key, std::optional<double> fallback, Range range) {
  const ConfigValue value = get(key);
  if (value.missing_or_null()) {
    if (!fallback) fail_at(key_path(key), "is required: a number in " + range.text(), value);
    return *fallback;
  }
  const double number = finite_number(value, key_path(key));
  if (!range.contains(number)) fail_at(key_path(key), "is out of range " + range.text(), value);
  return number;
}

int ConfigSection::integer(const std::string& key, std::optional<int> fallback, int lo, int hi) {
  const ConfigValue value = get(key);
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (value.missing_or_null()) {
    if (!fallback) fail_at(key_path(key), "is required: an integer in " + range, value);
    return *fallback;
  }
  const double number = finite_number(value, key_path(key));
  if (number != std::floor(number)) fail_at(key_path(key), "must be an integer", value);
  if (number < lo || number > hi) fail_at(key_path(key), "is out of range " + range, value);
  return static_cast<int>(number);
}

bool ConfigSection::boolean(const std::string& key, std::optional<bool> fallback) {
  const ConfigValue value = get(key);
  if (value.missing_or_null()) {
    if (!fallback) fail_at(key_path(key), "is required: true or false", value);
    return *fallback;
  }
  const std::optional<bool> result = value.boolean();
  if (!result) fail_at(key_path(key), "must be true or false", value);
  return *result;
}

std::string ConfigSection::text(const std::string& key, const std::optional<std::string>& fallback) {
  const ConfigValue value = get(key);
  if (value.missing_or_null()) {
    if (!fallback) fail_at(key_path(key), "is required", value);
    return *fallback;
  }
  const std::optional<std::string> result = value.text();
  if (!result) fail_at(key_path(key), "must be a string", value);
  return *result;
}

Vector ConfigSection::numbers(const std::string& key, Index length, const std::optional<Vector>& fallback,
                              Range range) {
  const ConfigValue value = get(key);
  if (value.missing_or_null()) {
    if (!fallback) fail_at(key_path(key), "is required: a list of " + std::to_string(length) + " numbers", value);
    return *fallback;
  }
  return number_list(value, key_path(key), length, range);
}

std::vector<double> ConfigSection::list(const std::string& key, Range range, bool integers) {
  const ConfigValue value = get(key);
  std::vector<double> result;
  if (value.missing_or_null()) return result;
  if (!value.is_sequence() || value.size() == 0) fail_at(key_path(key), "must be a non-empty list of numbers", value);
  for (std::size_t k = 0; k < value.size(); ++k) {
    const std::string entry = key_path(key) + "[" + std::to_string(k) + "]";
    const double number = finite_number(value[k], entry);
    if (!range.contains(number)) fail_at(entry, "is out of range " + range.text(), value[k]);
    if (integers && number != std::floor(number)) fail_at(entry, "must be an integer", value[k]);
    result.push_back(number);
  }
  return result;
}

std::vector<Vector> ConfigSection::rows(const std::string& key, Index row_length, std::size_t min_rows) {
  const ConfigValue value = get(key);
  std::vector<Vector> result;
  if (value.missing_or_null()) return result;
  if (!value.is_sequence() || value.size() < min_rows) {
    fail_at(key_path(key),
            "must be a list of at least " + std::to_string(min_rows) + " rows of " + std::to_string(row_length) +
                " numbers",
            value);
  }
  for (std::size_t k = 0; k < value.size(); ++k) {
    result.push_back(number_list(value[k], key_path(key) + "[" + std::to_string(k) + "]", row_length, kAnyNumber));
  }
  return result;
}

std::vector<ConfigSection> ConfigSection::sections(const std::string& key) {
  const ConfigValue value = get(key);
  std::vector<ConfigSection> result;
  if (value.missing_or_null()) return result;
  if (!value.is_sequence() || value.size() == 0) fail_at(key_path(key), "must be a non-empty list of mappings", value);
  for (std::size_t k = 0; k < value.size(); ++k) {
    const std::string entry = key_path(key) + "[" + std::to_string(k) + "]";
    if (!value[k].is_map()) fail_at(entry, "must be a mapping", value[k]);
    result.emplace_back(value[k], entry, source_);
  }
  return result;
}

std::vector<std::pair<std::string, ConfigSection>> ConfigSection::named_sections(const std::string& key) {
  const ConfigValue value = get(key);
  if (!value.missing_or_null() && !value.is_map()) fail_at(key_path(key), "must be a mapping", value);
  std::vector<std::pair<std::string, ConfigSection>> result;
  for (const auto& [name, item] : value.entries()) {
    const std::optional<std::string> text = name.is_scalar() ? name.text() : std::nullopt;
    if (!text) fail_at(key_path(key) + ".?", "has a key that is not a name", name);
    const std::string entry = key_path(key) + "." + *text;
    if (!item.is_map()) fail_at(entry, "must be a mapping", item);
    result.emplace_back(*text, ConfigSection(item, entry, source_));
  }
  return result;
}

void ConfigSection::finish() const {
  for (const auto& [name, value] : node_.entries()) {
    const std::optional<std::string> key = name.is_scalar() ? name.text() : std::nullopt;
    if (!key) fail_at(key_path("?"), "has a key that is not a name", name);
    if (!known_.contains(*key)) {
      std::string known;
      for (const std::string& k : known_) known += (known.empty() ? "" : ", ") + k;
      fail_at(key_path(*key), "is an unknown key (known here: " + known + ")", value);
    }
  }
}

void ConfigSection::allow_only(std::initializer_list<const char*> keys) {
  known_.insert(keys.begin(), keys.end());
  finish();
}

void ConfigSection::fail(const std::string& key, const std::string& problem) {
  fail_at(key_path(key), problem, get(key));
}

void ConfigSection::fail_at(const std::string& key_path, const std::string& problem, const ConfigValue& value) const {
  throw ConfigError(source_ + ": key '" + key_path + "' " + problem + " (value: " + value.describe() + ")");
}

double ConfigSection::finite_number(const ConfigValue& value, const std::string& path) const {
  const std::optional<double> number = value.number();
  if (!number || !std::isfinite(*number)) fail_at(path, "must be a finite number", value);
  return *number;
}

Vector ConfigSection::number_list(const ConfigValue& value, const std::string& path, Index length, Range range) const {
  if (!value.is_sequence() || static_cast<Index>(value.size()) != length) {
    fail_at(path, "must be a list of " + std::to_string(length) + " numbers", value);
  }
  Vector result(length);
  for (Index k = 0; k < length; ++k) {
    result[k] = finite_number(value[static_cast<std::size_t>(k)], path + "[" + std::to_string(k) + "]");
    if (!range.contains(result[k])) fail_at(path, "has an entry out of range " + range.text(), value);
  }
  return result;
}

}  // namespace stealthcov::io
