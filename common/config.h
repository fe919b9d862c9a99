#pragma once

/// @file
/// Validated YAML configuration. Every module reads its part of `deploy/config/*.yaml` through
/// ConfigNode, so every configuration error names the file, the key and what was wrong.

#include <filesystem>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace cranepick {

/// A configuration value that is missing, malformed or out of range.
/// what() reads `<file>: <key>: <problem>`.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, std::string key, std::string problem);

  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string file_;
  std::string key_;
  std::string problem_;
};

/// A YAML mapping that remembers which file and key path it came from.
/// Accessors convert units at the edge: `Degrees()` returns radians, `Millimetres()` metres.
class ConfigNode {
 public:
  /// Parses `file`; throws ConfigError when it cannot be read, is not YAML, or is not a mapping.
  static ConfigNode LoadFile(const std::filesystem::path& file);
  /// Parses YAML text; `source` names it in error messages.
  static ConfigNode Parse(const std::string& text, const std::string& source);

  /// The mapping at `key`; throws when it is missing or not a mapping.
  ConfigNode Child(std::string_view key) const;
  bool Has(std::string_view key) const;

  /// A finite number at `key`; throws when missing, not a number, or not finite.
  double Number(std::string_view key) const;
  /// Number(key) that must lie in [lo, hi].
  double NumberIn(std::string_view key, double lo, double hi) const;
  /// Number(key) that must be > 0.
  double Positive(std::string_view key) const;
  /// Number(key) in degrees, returned in radians.
  double Degrees(std::string_view key) const;
  /// An integer at `key` in [lo, hi].
  int Integer(std::string_view key, int lo, int hi) const;
  std::string String(std::string_view key) const;
  /// `true` or `false` at `key` (YAML 1.2's spelling only: not yes/no/on/off, not 0/1).
  bool Boolean(std::string_view key) const;
  /// A sequence of exactly `n` finite numbers.
  std::vector<double> Numbers(std::string_view key, std::size_t n) const;

  /// Throws when the mapping holds a key outside `allowed` (catches typos).
  void ExpectOnlyKeys(std::initializer_list<std::string_view> allowed) const;

  /// Throws ConfigError for `key` below this node.
  [[noreturn]] void Fail(std::string_view key, const std::string& problem) const;

  const std::string& file() const { return *file_; }
  /// Dotted path of this node from the document root ("" at the root).
  const std::string& path() const { return path_; }

 private:
  ConfigNode(const YAML::Node& node, std::shared_ptr<const std::string> file, std::string path);
  std::string KeyPath(std::string_view key) const;
  YAML::Node Required(std::string_view key) const;

  YAML::Node node_;
  std::shared_ptr<const std::string> file_;
  std::string path_;
};

}  // namespace cranepick
