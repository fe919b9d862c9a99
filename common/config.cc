#include "common/config.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "common/angles.h"

namespace cranepick {

ConfigError::ConfigError(std::string file, std::string key, std::string problem)
    : std::runtime_error(file + ": " + key + ": " + problem),
      file_(std::move(file)),
      key_(std::move(key)),
      problem_(std::move(problem)) {}

ConfigNode::ConfigNode(const YAML::Node& node, std::shared_ptr<const std::string> file,
                       std::string path)
    : node_(node), file_(std::move(file)), path_(std::move(path)) {}

ConfigNode ConfigNode::LoadFile(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) {
    throw ConfigError(file.string(), "(file)", "cannot be opened for reading");
  }
  std::stringstream text;
  text << in.rdbuf();
  return Parse(text.str(), file.string());
}

ConfigNode ConfigNode::Parse(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(
        source, "(document)",
        "is not valid YAML: " + e.msg + " at line " + std::to_string(e.mark.line + 1));
  }
  if (!root.IsMap()) {
    throw ConfigError(source, "(document)", "must be a YAML mapping");
  }
  return ConfigNode(root, std::make_shared<const std::string>(source), "");
}

std::string ConfigNode::KeyPath(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

void ConfigNode::Fail(std::string_view key, const std::string& problem) const {
  throw ConfigError(*file_, KeyPath(key), problem);
}

bool ConfigNode::Has(std::string_view key) const {
  return static_cast<bool>(node_[std::string(key)]);
}

YAML::Node ConfigNode::Required(std::string_view key) const {
  YAML::Node value = node_[std::string(key)];
  if (!value) {
    Fail(key, "is missing");
  }
  return value;
}

ConfigNode ConfigNode::Child(std::string_view key) const {
  YAML::Node value = Required(key);
  if (!value.IsMap()) {
    Fail(key, "must be a mapping");
  }
  return ConfigNode(value, file_, KeyPath(key));
}

double ConfigNode::Number(std::string_view key) const {
  const YAML::Node value = Required(key);
  double number = 0.0;
  if (!value.IsScalar() || !YAML::convert<double>::decode(value, number)) {
    Fail(key, "must be a number");
  }
  if (!std::isfinite(number)) {
    Fail(key, "must be finite");
  }
  return number;
}

double ConfigNode::NumberIn(std::string_view key, double lo, double hi) const {
  const double number = Number(key);
  if (number < lo || number > hi) {
    std::ostringstream problem;
    problem << "must lie in [" << lo << ", " << hi << "] (got " << number << ")";
    Fail(key, problem.str());
  }
  return number;
}

double ConfigNode::Positive(std::string_view key) const {
  const double number = Number(key);
  if (number <= 0.0) {
    std::ostringstream problem;
    problem << "must be positive (got " << number << ")";
    Fail(key, problem.str());
  }
  return number;
}

double ConfigNode::Degrees(std::string_view key) const { return Radians(Number(key)); }

int ConfigNode::Integer(std::string_view key, int lo, int hi) const {
  const YAML::Node value = Required(key);
  int number = 0;
  if (!value.IsScalar() || !YAML::convert<int>::decode(value, number)) {
    Fail(key, "must be an integer");
  }
  if (number < lo || number > hi) {
    Fail(key, "must lie in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " +
                  std::to_string(number) + ")");
  }
  return number;
}

std::string ConfigNode::String(std::string_view key) const {
  const YAML::Node value = Required(key);
  if (!value.IsScalar()) {
    Fail(key, "must be a string");
  }
  return value.as<std::string>();
}

bool ConfigNode::Boolean(std::string_view key) const {
  const YAML::Node value = Required(key);
  // A quoted 'true' is a string (yaml-cpp tags quoted scalars "!").
  if (value.IsScalar() && value.Tag() != "!") {
    if (value.Scalar() == "true") return true;
    if (value.Scalar() == "false") return false;
  }
  Fail(key, "must be true or false");
}

std::vector<double> ConfigNode::Numbers(std::string_view key, std::size_t n) const {
  const YAML::Node value = Required(key);
  if (!value.IsSequence() || value.size() != n) {
    Fail(key, "must be a sequence of " + std::to_string(n) + " numbers");
  }
  std::vector<double> numbers;
  numbers.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    double number = 0.0;
    if (!value[i].IsScalar() || !YAML::convert<double>::decode(value[i], number) ||
        !std::isfinite(number)) {
      Fail(key, "element " + std::to_string(i) + " must be a finite number");
    }
    numbers.push_back(number);
  }
  return numbers;
}

void ConfigNode::ExpectOnlyKeys(std::initializer_list<std::string_view> allowed) const {
  if (!node_.IsMap()) return;  // a section that is not a map is refused where it is read
  for (const auto& entry : node_) {
    // A key that is itself a list or a map (`? [a, b]: 1`) is refused by name, not by yaml-cpp's
    // bad conversion (found by tests/fuzz/config_fuzz.cc).
    if (!entry.first.IsScalar()) Fail("(a key)", "is a list or a map, not a name");
    const auto key = entry.first.as<std::string>();
    bool known = false;
    for (const std::string_view name : allowed) {
      known = known || key == name;
    }
    if (!known) {
      std::string list;
      for (const std::string_view name : allowed) {
        list += (list.empty() ? "" : ", ") + std::string(name);
      }
      Fail(key, "is not a known key (expected one of: " + list + ")");
    }
  }
}

}  // namespace cranepick
