// libFuzzer target: whatever text a config file holds, the project's parsers either accept it
// or throw ConfigError naming the file, the key and the problem; they never crash, hang or let
// another exception (yaml-cpp's, std::out_of_range, ...) escape. One input is parsed as a
// crane.yaml, a camera.yaml and a sequencer.yaml (against the shipped crane). Built in the
// sanitizer build (scripts/sanitize); corpus in tests/fuzz/corpus/config (the shipped configs).

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string>

#include "camera/camera_config.h"
#include "common/config.h"
#include "kinematics/crane_model.h"
#include "sequencer/config.h"
#include "tests/build_paths.h"

namespace {

const cranepick::kinematics::CraneModel& ShippedCrane() {
  static const cranepick::kinematics::CraneModel model =
      cranepick::kinematics::ParseCraneModel(cranepick::ConfigNode::LoadFile(
          (cranepick::build_tree::SourceDir() / "deploy/config/crane.yaml").string()));
  return model;
}

template <typename F>
void OnlyConfigErrors(F parse) {
  try {
    parse();
  } catch (const cranepick::ConfigError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::optional<cranepick::ConfigNode> root;
  try {
    root = cranepick::ConfigNode::Parse(text, "fuzz.yaml");
  } catch (const cranepick::ConfigError& e) {
    // A refusal must say where: the message starts with the file's name.
    if (std::string(e.what()).rfind("fuzz.yaml", 0) != 0) std::abort();
    return 0;
  }
  OnlyConfigErrors([&] { (void)cranepick::kinematics::ParseCraneModel(*root); });
  OnlyConfigErrors([&] { (void)cranepick::camera::ParseCameraGeometry(*root); });
  OnlyConfigErrors(
      [&] { (void)cranepick::sequencer::ParseSequencerConfig(*root, ShippedCrane(), "/tmp"); });
  return 0;
}
