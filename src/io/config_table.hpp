#pragma once
// The table of a scenario file's keys: each key once, with how it is read (type, range or names,
// default from the typed structs), how it is written into summary.json's `parameters`, and its
// line of the README's configuration table. Private to config.cpp.
#include <filesystem>
#include <functional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/config_reader.hpp"

namespace stealthcov::io::config_table {

// What a key's reader may look at besides its own section.
struct Context {
  std::filesystem::path base_dir;  // relative files are resolved against it
  ConfigValue root;
  bool given(const std::string& dotted_path) const;
};

struct Key {
  std::string section;  // "reconstruction.stereo.sgbm"; "" at the top level
  std::string name;
  std::string allowed;       // README: the values it takes
  std::string doc;           // README: what it means
  std::string default_text;  // README: the default where the typed structs do not hold it
  std::function<void(ConfigSection&, ScenarioConfig&, const Context&)> read;
  std::function<nlohmann::json(const ScenarioConfig&)> write;  // null: not in the parameters
  std::function<bool(const ScenarioConfig&)> applies;          // null: always

  std::string path() const { return section.empty() ? name : section + "." + name; }
  bool applies_to(const ScenarioConfig& config) const { return !applies || applies(config); }
};

std::string allowed_text(Range range);
std::string allowed_integers(int lo, int hi);
nlohmann::json vector_json(const Vector& v);

constexpr double kDegree = 0.017453292519943295;  // π / 180

// Adds the keys of one section whose values are members of one struct, found in the scenario by
// `project` (a generic lambda `[](auto& c) -> auto& { return c.simulation.grid; }`). Each key
// reads with the member's current value as its default, so the structs hold every default.
template <typename Project>
class SectionKeys {
 public:
  using Owner = std::remove_cvref_t<std::invoke_result_t<Project&, ScenarioConfig&>>;

  SectionKeys(std::vector<Key>& table, std::string section, Project project)
      : table_(table), section_(std::move(section)), project_(project) {}

  SectionKeys& number(const char* name, double Owner::*member, Range range, const char* doc) {
    const Project project = project_;
    return add(name, allowed_text(range), doc,
               [=](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 double& value = project(c).*member;
                 value = s.number(name, value, range);
               },
               [=](const ScenarioConfig& c) { return nlohmann::json(project(c).*member); });
  }

  // Written in degrees, held in radians.
  SectionKeys& degrees(const char* name, double Owner::*member, Range degree_range, const char* doc) {
    const Project project = project_;
    return add(name, allowed_text(degree_range), doc,
               [=](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 double& value = project(c).*member;
                 value = s.number(name, value / kDegree, degree_range) * kDegree;
               },
               [=](const ScenarioConfig& c) { return nlohmann::json(project(c).*member / kDegree); });
  }

  template <typename Integer>
  SectionKeys& integer(const char* name, Integer Owner::*member, int lo, int hi, const char* doc) {
    const Project project = project_;
    return add(name, allowed_integers(lo, hi), doc,
               [=](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 Integer& value = project(c).*member;
                 value = static_cast<Integer>(s.integer(name, static_cast<int>(value), lo, hi));
               },
               [=](const ScenarioConfig& c) { return nlohmann::json(project(c).*member); });
  }

  SectionKeys& flag(const char* name, bool Owner::*member, const char* doc) {
    const Project project = project_;
    return add(name, "`true`, `false`", doc,
               [=](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 bool& value = project(c).*member;
                 value = s.boolean(name, value);
               },
               [=](const ScenarioConfig& c) { return nlohmann::json(project(c).*member); });
  }

  SectionKeys& text(const char* name, std::string Owner::*member, const char* doc) {
    const Project project = project_;
    return add(name, "text", doc,
               [=](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 std::string& value = project(c).*member;
                 value = s.text(name, value);
               },
               [=](const ScenarioConfig& c) { return nlohmann::json(project(c).*member); });
  }

  template <typename Enum>
  SectionKeys& choice(const char* name, Enum Owner::*member, const Names<Enum>& names, const char* doc) {
    const Project project = project_;
    std::string allowed;
    for (const auto& entry : names) allowed += (allowed.empty() ? "`" : ", `") + entry.first + "`";
    return add(name, allowed, doc,
               [=, &names](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 Enum& value = project(c).*member;
                 value = s.choice<Enum>(name, value, names);
               },
               [=, &names](const ScenarioConfig& c) { return nlohmann::json(name_of(names, project(c).*member)); });
  }

  // A fixed-size vector written as a list of its numbers.
  template <typename FixedVector>
  SectionKeys& numbers(const char* name, FixedVector Owner::*member, Range range, const char* doc) {
    const Project project = project_;
    constexpr Index length = FixedVector::RowsAtCompileTime;
    const std::string each = range.lo == kAnyNumber.lo && range.hi == kAnyNumber.hi ? "" : ", each " + allowed_text(range);
    return add(name, std::to_string(length) + " numbers" + each, doc,
               [=](ConfigSection& s, ScenarioConfig& c, const Context&) {
                 FixedVector& value = project(c).*member;
                 value = s.numbers(name, length, Vector(value), range);
               },
               [=](const ScenarioConfig& c) { return vector_json(project(c).*member); });
  }

  // A key whose reading and writing do not fit the forms above.
  SectionKeys& custom(const char* name, std::string allowed, const char* doc,
                      std::function<void(ConfigSection&, ScenarioConfig&, const Context&)> read,
                      std::function<nlohmann::json(const ScenarioConfig&)> write) {
    return add(name, std::move(allowed), doc, std::move(read), std::move(write));
  }

  // The last key is read (and written) only where `applies` holds; elsewhere it is unknown.
  SectionKeys& when(std::function<bool(const ScenarioConfig&)> applies) {
    table_.back().applies = std::move(applies);
    return *this;
  }
  // The last key's default as the README shows it, where no struct holds it.
  SectionKeys& default_is(const char* text) {
    table_.back().default_text = text;
    return *this;
  }

  Project project() const { return project_; }

 private:
  SectionKeys& add(const char* name, std::string allowed, const char* doc,
                   std::function<void(ConfigSection&, ScenarioConfig&, const Context&)> read,
                   std::function<nlohmann::json(const ScenarioConfig&)> write) {
    table_.push_back(Key{.section = section_, .name = name, .allowed = std::move(allowed), .doc = doc,
                         .read = std::move(read), .write = std::move(write)});
    return *this;
  }

  std::vector<Key>& table_;
  std::string section_;
  Project project_;
};

}  // namespace stealthcov::io::config_table
