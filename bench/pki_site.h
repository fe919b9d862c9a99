#pragma once

/// @file
/// cranepick-pki for the benches and tests that make a throwaway site of their own
/// (docs/security.md): the source tree's tool in a build, the installed one (PATH) once
/// packaged.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/process.h"
#include "tests/build_paths.h"

namespace cranepick {

/// Runs `cranepick-pki ARGS` for each of `commands` in turn, its output in `log`; throws
/// std::runtime_error with that output when one fails or runs past a minute.
inline void RunPki(const std::vector<std::vector<std::string>>& commands,
                   const std::filesystem::path& log) {
  const std::filesystem::path source_tool =
      build_tree::SourceDir() / "deploy/security/cranepick-pki";
  const std::filesystem::path tool =
      std::filesystem::exists(source_tool) ? source_tool : std::filesystem::path("cranepick-pki");
  for (const std::vector<std::string>& args : commands) {
    ChildProcess pki(tool, args, log, {.environment = {}, .search_path = true});
    if (pki.Wait(std::chrono::minutes(1)) != 0) {
      std::ifstream in(log);
      throw std::runtime_error("cranepick-pki " + args.front() +
                               " failed: " + std::string(std::istreambuf_iterator<char>(in), {}));
    }
  }
}

}  // namespace cranepick
