#pragma once

/// @file
/// The two errors of the detection runtime: a frame it cannot use, a model it cannot load.

#include <stdexcept>

namespace cranepick::detection {

/// A frame the pipeline cannot use (empty, wrong type, size mismatch, no valid depth); the
/// message names the problem and the offending values.
class FrameError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A model directory or manifest the pipeline cannot load; the message reads
/// "<file>: <key>: <problem>" where a key is at fault.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace cranepick::detection
