// JSON configuration files (rig.json, probe.json, shot.json, scene files), read strictly:
//  - a "schema": "vbl.<kind>/<version>" field says what the file is; another kind or a newer
//    version is an error;
//  - every field is read through a ConfigNode, which remembers what was read; Finish() rejects
//    whatever was not (unknown fields are errors, not ignored);
//  - every error names the file and the JSON pointer of the field: "rig.json: /sensors/2/gain:
//    expected a number, got a string".
#pragma once

#include <nlohmann/json.hpp>

#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace vbl {

class ConfigNode {
 public:
  ConfigNode(const nlohmann::json& value, std::string file, std::string pointer = "");

  const std::string& file() const { return state_->file; }
  const std::string& pointer() const { return state_->pointer; }
  const nlohmann::json& json() const { return *state_->value; }
  bool Has(const std::string& key) const;

  // Typed fields. T is bool, int, double, std::string or std::vector of those.
  template <class T>
  T Required(const std::string& key);
  template <class T>
  T Optional(const std::string& key, T fallback);
  template <class T>
  std::optional<T> Maybe(const std::string& key);

  // Numbers with an allowed closed range [lo, hi]; the error names the value and the range.
  double Number(const std::string& key, double fallback, double lo, double hi);
  double RequiredNumber(const std::string& key, double lo, double hi);
  int Integer(const std::string& key, int fallback, int lo, int hi);
  // A string that must be one of `allowed`.
  std::string Choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& allowed);

  // Accepts `key` without reading it (free-form information such as a fit report).
  void Allow(const std::string& key) { state_->read.insert(key); }

  ConfigNode Object(const std::string& key);  // required object
  std::vector<ConfigNode> Array(const std::string& key, bool required = true);  // of objects

  // Throws for the first field of this node (or any node taken from it) that nobody read.
  void Finish() const;

  [[noreturn]] void FailAt(const std::string& key, const std::string& message) const;

 private:
  struct State {
    const nlohmann::json* value;
    std::string file;
    std::string pointer;
    std::set<std::string> read;
    std::vector<std::shared_ptr<State>> children;
  };
  explicit ConfigNode(std::shared_ptr<State> state) : state_(std::move(state)) {}
  const nlohmann::json& Field(const std::string& key);
  // `where`: the field's pointer below this node, already escaped ("center_px/0").
  template <class T>
  T Convert(const std::string& where, const nlohmann::json& v) const;
  [[noreturn]] void FailAtPointer(const std::string& where, const std::string& message) const;

  std::shared_ptr<State> state_;
};

// A parsed config file; owns the JSON the nodes point into.
class ConfigFile {
 public:
  // Parses `path` and checks "schema" is "vbl.<kind>/<v>" with 1 <= v <= max_version.
  ConfigFile(const std::string& path, const std::string& kind, int max_version);
  // The same from text (for tests and embedded configs); `name` stands for the file in errors.
  static ConfigFile FromText(const std::string& text, const std::string& name,
                             const std::string& kind, int max_version);

  ConfigNode& root() { return root_; }
  int version() const { return version_; }

 private:
  ConfigFile(nlohmann::json json, const std::string& name, const std::string& kind,
             int max_version);
  std::unique_ptr<nlohmann::json> json_;
  ConfigNode root_;
  int version_ = 0;
};

// Parses JSON text; a syntax error names `name`, the line and the column.
nlohmann::json ParseJsonText(const std::string& text, const std::string& name);
nlohmann::json ParseJsonFile(const std::string& path);

}  // namespace vbl
