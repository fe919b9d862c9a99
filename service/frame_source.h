#pragma once

/// @file
/// Where graspd takes the frame of a request that carries none (DESIGN.md §3, docs/service.md):
/// the newest frame from `camera/rgbd` (LatestFrameSource, fed by graspd's DDS thread), the
/// RGB-D pairs of a directory as crane-sim writes them (FileFrameSource), or nothing
/// (InlineOnlySource: every request must carry its frame).

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "detection/pipeline.h"

namespace cranepick::service {

/// No frame to detect on (none fresh enough, none configured); the message says why.
class NoFrameError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Why a frame that arrived on `camera/rgbd` must not be detected on.
struct FrameRefusal {
  const char* check;   ///< the graspd.yaml key that refused it: "frames.frame_id", ...
  std::string reason;  ///< names the camera or the stamp, the limit and the key
};

/// The refusal of a frame from another camera than `frame_id` (unless that is empty), or one
/// whose stamp lies more than `max_skew` before or after `now_s` (unless that is 0); nullopt when
/// it may be detected on.
std::optional<FrameRefusal> CheckCameraFrame(const detection::RgbdFrame& frame,
                                             const std::string& frame_id,
                                             std::chrono::milliseconds max_skew, double now_s);

/// A source of frames for requests without an inline frame. Next() runs on graspd's worker
/// thread only; implementations say what else is thread-safe.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// The frame to detect on now. Throws NoFrameError when there is none and
  /// detection::FrameError when the frame there is cannot be used.
  virtual detection::RgbdFrame Next() = 0;
  /// The stamp of the newest frame the source holds (s), or nullopt.
  virtual std::optional<double> NewestStamp() const = 0;
};

/// The newest frame from the camera topic. Offer() and OfferError() come from the DDS thread;
/// Next() waits up to `wait` for a frame that arrived less than `max_age` ago. Thread-safe.
class LatestFrameSource final : public FrameSource {
 public:
  LatestFrameSource(std::chrono::milliseconds max_age, std::chrono::milliseconds wait);

  /// A new frame arrived now. The frame it replaces becomes the spare.
  void Offer(detection::RgbdFrame frame);
  /// The spare (empty at first): the frame an Offer() replaced, for the DDS thread to decode the
  /// next one into (messaging::DecodeFrameInto reuses its buffers once the worker has let go of
  /// them), so that frames at camera rate do not churn the heap. Hand it back with KeepSpare()
  /// when nothing is offered.
  detection::RgbdFrame TakeSpare();
  void KeepSpare(detection::RgbdFrame frame);
  /// A new sample arrived now that does not decode; a request that finds it the newest gets
  /// detection::FrameError with `problem`.
  void OfferError(std::string problem);
  /// Wakes a waiting Next(), which then throws NoFrameError (shutdown).
  void Stop();

  detection::RgbdFrame Next() override;
  std::optional<double> NewestStamp() const override;

 private:
  using Clock = std::chrono::steady_clock;

  std::chrono::milliseconds max_age_;
  std::chrono::milliseconds wait_;
  mutable std::mutex mutex_;
  std::condition_variable arrived_;
  std::optional<detection::RgbdFrame> frame_;  // the newest good frame
  detection::RgbdFrame spare_;                 // the one before, its buffers to be reused
  std::string problem_;                        // the newest sample's error, if it was bad
  Clock::time_point arrival_{};
  bool stopped_ = false;
};

/// The RGB-D pairs of a directory, in name order, one per call, starting over after the last.
/// Layouts: `DIR/rgb.png` + `DIR/depth.png` (crane-sim render) or `DIR/rgb/<name>.png` +
/// `DIR/depth/<name>.png` (crane-sim dataset, OCID_grasp). Colour 8-bit, depth 16-bit PNG in
/// millimetres with 0 for none. The camera of a pair comes from its scene record
/// (`DIR/scene.json` or `DIR/scenes/<name>.json`, key `camera`), else from `DIR/camera.yaml`,
/// else from `camera_file`. Files are read at each Next(), so a directory may be refilled while
/// graspd runs (the list of pairs is fixed at construction). The stamp is the time of reading.
class FileFrameSource final : public FrameSource {
 public:
  /// Throws std::runtime_error naming the directory when it holds no pair.
  FileFrameSource(const std::filesystem::path& directory, const std::filesystem::path& camera_file);

  /// Throws detection::FrameError naming the file that is missing or malformed.
  detection::RgbdFrame Next() override;
  std::optional<double> NewestStamp() const override;

  std::size_t size() const { return pairs_.size(); }

 private:
  struct Pair {
    std::filesystem::path rgb;
    std::filesystem::path depth;
    std::filesystem::path scene;  // may not exist
  };

  std::vector<Pair> pairs_;
  std::filesystem::path camera_yaml_;
  std::size_t next_ = 0;
  mutable std::mutex mutex_;
  std::optional<double> newest_stamp_;
};

/// No source: Next() throws NoFrameError saying that requests must carry their frame.
class InlineOnlySource final : public FrameSource {
 public:
  detection::RgbdFrame Next() override;
  std::optional<double> NewestStamp() const override { return std::nullopt; }
};

/// Reads one RGB-D pair and its camera as FileFrameSource does; `scene` and `camera_yaml` are
/// tried in that order (a path that does not exist is skipped). Throws detection::FrameError
/// naming the file.
detection::RgbdFrame ReadFramePair(const std::filesystem::path& rgb,
                                   const std::filesystem::path& depth,
                                   const std::filesystem::path& scene,
                                   const std::filesystem::path& camera_yaml);

/// Seconds since the Unix epoch, now.
double WallClockSeconds();

}  // namespace cranepick::service
