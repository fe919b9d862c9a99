#include "tests/build_paths.h"

namespace cranepick::build_tree {

std::filesystem::path SourceDir() { return CRANEPICK_SOURCE_DIR; }

std::filesystem::path BinDir() { return CRANEPICK_BIN_DIR; }

std::string LoopbackDdsUri() {
  return "file://" + (SourceDir() / "deploy/cyclonedds/loopback.xml").string();
}

}  // namespace cranepick::build_tree
