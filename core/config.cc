#include "core/config.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <fstream>
#include <sstream>

#include "core/error.h"

namespace vbl {
namespace {

std::string TypeName(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean";
  if (v.is_number()) return "a number";
  if (v.is_string()) return "a string";
  if (v.is_array()) return "an array";
  return "an object";
}

// Escapes a key for a JSON pointer (RFC 6901).
std::string PointerToken(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

template <class T>
constexpr const char* Expected() {
  if constexpr (std::is_same_v<T, bool>) return "a boolean";
  else if constexpr (std::is_same_v<T, int>) return "an integer";
  else if constexpr (std::is_same_v<T, double>) return "a number";
  else if constexpr (std::is_same_v<T, std::string>) return "a string";
  else return "an array";
}

}  // namespace

ConfigNode::ConfigNode(const nlohmann::json& value, std::string file, std::string pointer)
    : state_(std::make_shared<State>(State{&value, std::move(file), std::move(pointer), {}, {}})) {
  if (!value.is_object()) {
    Fail("{}: {}: expected an object, got {}", state_->file,
         state_->pointer.empty() ? "/" : state_->pointer, TypeName(value));
  }
}

bool ConfigNode::Has(const std::string& key) const { return state_->value->contains(key); }

void ConfigNode::FailAt(const std::string& key, const std::string& message) const {
  FailAtPointer(PointerToken(key), message);
}

void ConfigNode::FailAtPointer(const std::string& where, const std::string& message) const {
  Fail("{}: {}/{}: {}", state_->file, state_->pointer, where, message);
}

const nlohmann::json& ConfigNode::Field(const std::string& key) {
  state_->read.insert(key);
  return state_->value->at(key);
}

template <class T>
T ConfigNode::Convert(const std::string& where, const nlohmann::json& v) const {
  if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) FailAtPointer(where, fmt::format("expected a boolean, got {}", TypeName(v)));
    return v.get<bool>();
  } else if constexpr (std::is_same_v<T, int>) {
    if (!v.is_number_integer()) FailAtPointer(where, fmt::format("expected an integer, got {}", TypeName(v)));
    // Unsigned values above INT64_MAX are stored apart: compare before converting.
    if (v.is_number_unsigned() && v.get<unsigned long long>() > unsigned(INT32_MAX)) {
      FailAtPointer(where, fmt::format("integer {} out of range", v.get<unsigned long long>()));
    }
    const auto x = v.get<long long>();
    if (x < INT32_MIN || x > INT32_MAX) FailAtPointer(where, fmt::format("integer {} out of range", x));
    return int(x);
  } else if constexpr (std::is_same_v<T, double>) {
    if (!v.is_number()) FailAtPointer(where, fmt::format("expected a number, got {}", TypeName(v)));
    return v.get<double>();
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (!v.is_string()) FailAtPointer(where, fmt::format("expected a string, got {}", TypeName(v)));
    return v.get<std::string>();
  } else {
    using E = typename T::value_type;
    if (!v.is_array()) FailAtPointer(where, fmt::format("expected an array, got {}", TypeName(v)));
    T out;
    for (std::size_t i = 0; i < v.size(); ++i) out.push_back(Convert<E>(fmt::format("{}/{}", where, i), v[i]));
    return out;
  }
}

template <class T>
T ConfigNode::Required(const std::string& key) {
  if (!Has(key)) FailAt(key, "required field is missing");
  return Convert<T>(PointerToken(key), Field(key));
}

template <class T>
T ConfigNode::Optional(const std::string& key, T fallback) {
  if (!Has(key)) return fallback;
  return Convert<T>(PointerToken(key), Field(key));
}

template <class T>
std::optional<T> ConfigNode::Maybe(const std::string& key) {
  if (!Has(key)) return std::nullopt;
  return Convert<T>(PointerToken(key), Field(key));
}

#define VBL_CONFIG_INSTANTIATE(T)                                        \
  template T ConfigNode::Required<T>(const std::string&);                \
  template T ConfigNode::Optional<T>(const std::string&, T);             \
  template std::optional<T> ConfigNode::Maybe<T>(const std::string&);
VBL_CONFIG_INSTANTIATE(bool)
VBL_CONFIG_INSTANTIATE(int)
VBL_CONFIG_INSTANTIATE(double)
VBL_CONFIG_INSTANTIATE(std::string)
VBL_CONFIG_INSTANTIATE(std::vector<double>)
VBL_CONFIG_INSTANTIATE(std::vector<int>)
VBL_CONFIG_INSTANTIATE(std::vector<std::string>)
#undef VBL_CONFIG_INSTANTIATE

// Values in messages with 6 significant digits: a number of 300 digits stays one line.
double ConfigNode::Number(const std::string& key, double fallback, double lo, double hi) {
  const double v = Optional<double>(key, fallback);
  if (!(v >= lo && v <= hi)) FailAt(key, fmt::format("{:.6g} is out of range [{:.6g}, {:.6g}]", v, lo, hi));
  return v;
}

double ConfigNode::RequiredNumber(const std::string& key, double lo, double hi) {
  const double v = Required<double>(key);
  if (!(v >= lo && v <= hi)) FailAt(key, fmt::format("{:.6g} is out of range [{:.6g}, {:.6g}]", v, lo, hi));
  return v;
}

int ConfigNode::Integer(const std::string& key, int fallback, int lo, int hi) {
  const int v = Optional<int>(key, fallback);
  if (v < lo || v > hi) FailAt(key, fmt::format("{} is out of range [{}, {}]", v, lo, hi));
  return v;
}

std::string ConfigNode::Choice(const std::string& key, const std::string& fallback,
                               const std::vector<std::string>& allowed) {
  const std::string v = Optional<std::string>(key, fallback);
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    FailAt(key, fmt::format("'{}' is not one of: {}", v, fmt::join(allowed, ", ")));
  }
  return v;
}

ConfigNode ConfigNode::Object(const std::string& key) {
  if (!Has(key)) FailAt(key, "required object is missing");
  const nlohmann::json& v = Field(key);
  if (!v.is_object()) FailAt(key, fmt::format("expected an object, got {}", TypeName(v)));
  ConfigNode child(v, state_->file, state_->pointer + "/" + PointerToken(key));
  state_->children.push_back(child.state_);
  return child;
}

std::vector<ConfigNode> ConfigNode::Array(const std::string& key, bool required) {
  std::vector<ConfigNode> out;
  if (!Has(key)) {
    if (required) FailAt(key, "required array is missing");
    return out;
  }
  const nlohmann::json& v = Field(key);
  if (!v.is_array()) FailAt(key, fmt::format("expected an array, got {}", TypeName(v)));
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string pointer = fmt::format("{}/{}/{}", state_->pointer, PointerToken(key), i);
    if (!v[i].is_object()) {
      Fail("{}: {}: expected an object, got {}", state_->file, pointer, TypeName(v[i]));
    }
    ConfigNode child(v[i], state_->file, pointer);
    state_->children.push_back(child.state_);
    out.push_back(child);
  }
  return out;
}

void ConfigNode::Finish() const {
  for (auto it = state_->value->begin(); it != state_->value->end(); ++it) {
    if (!state_->read.count(it.key())) {
      std::vector<std::string> known(state_->read.begin(), state_->read.end());
      FailAt(it.key(), known.empty()
                           ? std::string("unknown field")
                           : fmt::format("unknown field (fields read here: {})",
                                         fmt::join(known, ", ")));
    }
  }
  for (const auto& child : state_->children) ConfigNode(child).Finish();
}

nlohmann::json ParseJsonText(const std::string& text, const std::string& name) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // Turn the byte offset into line:column.
    std::size_t line = 1, col = 1;
    for (std::size_t i = 0; i + 1 < e.byte && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    if (auto p = what.find("parse error"); p != std::string::npos) what = what.substr(p);
    Fail("{}:{}:{}: invalid JSON: {}", name, line, col, what);
  } catch (const nlohmann::json::exception& e) {
    // Not a syntax error but a value nlohmann cannot hold (406: a number beyond double, 1e400);
    // it gives no position. Strip its "[json.exception.out_of_range.406] " prefix.
    std::string what = e.what();
    if (auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    Fail("{}: invalid JSON: {}", name, what);
  }
}

nlohmann::json ParseJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail("{}: cannot open", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseJsonText(ss.str(), path);
}

ConfigFile::ConfigFile(const std::string& path, const std::string& kind, int max_version)
    : ConfigFile(ParseJsonFile(path), path, kind, max_version) {}

ConfigFile ConfigFile::FromText(const std::string& text, const std::string& name,
                                const std::string& kind, int max_version) {
  return ConfigFile(ParseJsonText(text, name), name, kind, max_version);
}

ConfigFile::ConfigFile(nlohmann::json json, const std::string& name, const std::string& kind,
                       int max_version)
    : json_(std::make_unique<nlohmann::json>(std::move(json))), root_(*json_, name) {
  const std::string schema = root_.Required<std::string>("schema");
  const std::string want = kind + "/";
  if (schema.compare(0, want.size(), want) != 0) {
    root_.FailAt("schema", fmt::format("'{}' is not a {} file (expected \"{}{}\")", schema, kind,
                                       want, max_version));
  }
  const std::string v = schema.substr(want.size());
  if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos || v.size() > 6) {
    root_.FailAt("schema", fmt::format("'{}': the version must be a number", schema));
  }
  version_ = std::stoi(v);
  if (version_ < 1 || version_ > max_version) {
    root_.FailAt("schema", fmt::format("version {} is not supported (this vbl reads {}/1 to {}/{})",
                                       version_, kind, kind, max_version));
  }
}

}  // namespace vbl
