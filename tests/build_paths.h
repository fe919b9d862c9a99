#pragma once

/// @file
/// Where this build tree found the repository and puts the project's executables, for the tests
/// and benches. The two paths are compiled into one object (tests/build_paths.cc, library
/// `cranepick_build_paths`) and nowhere else, so every other object's compile line is the same in
/// any clone and a clone in another folder takes them from the compiler cache (ccache's base_dir
/// rewrites the paths of a compile line's options, not the values of its definitions).

#include <filesystem>
#include <string>

namespace cranepick::build_tree {

/// The repository root.
std::filesystem::path SourceDir();

/// The folder of the project's executables (`<build>/bin`).
std::filesystem::path BinDir();

/// The loopback Cyclone DDS profile as a CYCLONEDDS_URI value: `file://<root>/deploy/cyclonedds/
/// loopback.xml`.
std::string LoopbackDdsUri();

}  // namespace cranepick::build_tree
