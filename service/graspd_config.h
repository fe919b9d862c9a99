#pragma once

/// @file
/// graspd's configuration (`deploy/config/graspd.yaml`, docs/service.md explains every key).

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "common/config.h"
#include "detection/pipeline.h"
#include "messaging/dds_security.h"

namespace cranepick::service {

/// Where graspd takes the frame of a request that carries none.
enum class FrameSourceKind {
  kDds,     ///< the newest frame on `camera/rgbd`
  kFiles,   ///< the RGB-D pairs of a directory, one after the other
  kInline,  ///< none: every request must carry its frame
};

/// "dds", "files", "inline".
const char* ToString(FrameSourceKind kind);

struct GraspdConfig {
  std::uint32_t domain = 0;                 ///< DDS domain id
  dds::SecuritySettings security_settings;  ///< dds.security, dds.allow_insecure
  /// Resolved from security_settings by graspd's main (dds::DaemonSecurity); none: no security.
  std::optional<dds::ParticipantSecurity> security;
  int queue_limit = 64;  ///< requests waiting beyond this are answered ERROR at once
  std::chrono::milliseconds status_period{1000};  ///< graspd/status publication period
  /// How long a reply waits for graspd's reply writer to match the requesting client's reader.
  std::chrono::milliseconds reply_match_timeout{5000};

  std::filesystem::path model_dir;  ///< the exported model (manifest.json and three graphs)
  detection::PipelineSettings pipeline;

  FrameSourceKind source = FrameSourceKind::kDds;
  std::chrono::milliseconds max_frame_age{1000};  ///< dds: by arrival at graspd
  std::chrono::milliseconds frame_wait{2000};  ///< dds: how long a request waits for a fresh frame
  /// dds: the only camera whose frames count (its frame_id); empty: any. A frame from another
  /// camera is refused by name (a mis-wired or second camera must not steer the crane).
  std::string frame_id;
  /// dds: a frame stamped more than this before (or after) graspd's clock is refused by name
  /// (a replayed or buffered frame, or a camera whose clock is not synchronised); 0: not checked.
  std::chrono::milliseconds max_stamp_skew{0};
  std::filesystem::path frames_dir;   ///< files: the directory
  std::filesystem::path camera_file;  ///< files: camera.yaml for pairs without a scene.json

  /// When set, every answered detection is recorded here as `request-NNNNNN.png` (the overlay,
  /// masks included) and `request-NNNNNN.json` (the reply, rejections included), NNNNNN counting
  /// from 1: what an integrator or `crane-sim run` looks at afterwards. Empty: nothing recorded.
  std::filesystem::path record_dir;

  /// The serving loop stops its watchdog pings when one request has run longer than this.
  std::chrono::milliseconds stuck_after{60000};

  /// After this long without a request the worker returns the memory the last requests freed to
  /// the system (malloc_trim): graspd's resident set between requests is then what it holds. The
  /// next request pays for the pages again (+23 ms on this machine). 0: never. Section `memory`,
  /// optional (this default without it).
  std::chrono::milliseconds trim_when_idle{1000};

  /// The allocator keeps large buffers (up to 64 MB) in the heap rather than mapping pages for
  /// each and trims the heap only above 512 MB free (mallopt, before the model loads): a request
  /// allocates and frees megabytes whose sizes change with every mask, and mapping them afresh
  /// cost an eighth of a request here. false: glibc's defaults. Section `memory`, optional (true
  /// without it, as graspd was before the key).
  bool large_buffers_in_heap = true;
};

/// Reads `file`. Relative paths in it are taken from the file's directory. Throws ConfigError
/// naming the file, the key and the problem.
GraspdConfig LoadGraspdConfig(const std::filesystem::path& file);
/// Same, from a parsed document; `base_dir` resolves relative paths.
GraspdConfig ParseGraspdConfig(const ConfigNode& root, const std::filesystem::path& base_dir);
/// `name` as a source kind; throws std::invalid_argument naming it otherwise.
FrameSourceKind ParseFrameSourceKind(const std::string& name);

/// "auto", "opencv" or "fast" as the pipeline's convolution (model.convolution, graspd
/// --convolution); std::invalid_argument naming the word for anything else.
detection::Convolution ParseConvolution(const std::string& name);

}  // namespace cranepick::service
