// graspd: the detection daemon (DESIGN.md §3, docs/service.md).
//
//   graspd --config deploy/config/graspd.yaml [--domain N] [--model DIR]
//          [--source dds|files|inline] [--frames-dir DIR] [--threads T]
//
// Loads the model once, serves detection requests over DDS until SIGTERM or SIGINT, then stops
// cleanly (exit 0). systemd: READY=1 once the model is loaded and DDS is up, WATCHDOG=1 from the
// serving loop, STOPPING=1 on the signal. Exit 2: bad configuration or command line; 1: the model
// or DDS failed.

#include <chrono>
#include <cstdio>
#include <ctime>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <malloc.h>
#include <signal.h>

#include "common/signals.h"
#include "service/graspd.h"
#include "service/graspd_config.h"
#include "service/systemd.h"

namespace {

using cranepick::service::Log;
using cranepick::service::LogPriority;

int Serve(const cranepick::service::GraspdConfig& config, const sigset_t& signals) {
  // A request allocates and frees megabytes (the graphs' blobs, the refiner's point features,
  // whose sizes change with every mask): keep them in the heap rather than mapping fresh pages
  // for each and trimming the heap after each free; that cost an eighth of a request on the
  // development VM (docs/benchmarks.md "The landing zones ask the image too"). What the requests
  // freed goes back to the system when graspd idles (memory.trim_when_idle_s: malloc_trim).
  if (config.large_buffers_in_heap) {
    mallopt(M_MMAP_THRESHOLD, 64 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
  }
  Log(LogPriority::kInfo, "loading model " + config.model_dir.string());
  cranepick::detection::Pipeline pipeline(config.model_dir, config.pipeline);
  cranepick::service::GraspServer server(config, pipeline);
  server.Start();
  const std::string ready = "model " + pipeline.model_id() + ", frame source " +
                            cranepick::service::ToString(config.source) + ", DDS domain " +
                            std::to_string(config.domain) + ", convolution " +
                            (pipeline.fast_convolution() ? "cranepick AVX-512F" : "OpenCV") +
                            (pipeline.refines_masks() ? ", masks refined" : ", coarse masks") +
                            (config.large_buffers_in_heap ? "" : ", allocator defaults");
  cranepick::service::Notify("READY=1\nSTATUS=serving: " + ready);
  Log(LogPriority::kNotice, "ready: " + ready);

  // Until a signal, or until the server ends by itself.
  const int signal = server.Running() ? cranepick::WaitForTerminationSignal(
                                            signals, std::chrono::milliseconds(200),
                                            [&server] { return server.Running(); })
                                      : 0;
  if (signal != 0) {
    Log(LogPriority::kNotice, std::string(signal == SIGTERM ? "SIGTERM" : "SIGINT") + ": stopping");
    cranepick::service::Notify("STOPPING=1\nSTATUS=stopping");
  }
  server.Stop();
  server.Wait();  // rethrows what ended the server early
  const cranepick::service::GraspServerStats stats = server.stats();
  Log(LogPriority::kNotice, "stopped after " + std::to_string(stats.requests) + " replies (" +
                                std::to_string(stats.errors) + " errors)");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Signals are read by sigtimedwait on the main thread: block them before any thread starts
  // (Cyclone's included), so that every thread inherits the mask.
  const sigset_t signals = cranepick::BlockTerminationSignals();

  CLI::App app{"graspd: grasp detection over DDS"};
  std::string config_file;
  std::optional<std::uint32_t> domain;
  std::string model_dir;
  std::string source;
  std::string frames_dir;
  std::optional<int> threads;
  std::string convolution;
  std::optional<bool> refine_masks;
  std::string record_dir;
  std::string dds_security;
  app.add_option("--config", config_file, "graspd.yaml")->required();
  app.add_option("--dds-security", dds_security,
                 "DDS Security participant folder (overrides dds.security; docs/security.md)");
  app.add_option("--record", record_dir,
                 "record every detection's overlay and reply in this directory (created)");
  app.add_option("--domain", domain, "DDS domain id (overrides dds.domain)")
      ->check(CLI::Range(0, 232));
  app.add_option("--model", model_dir, "model directory (overrides model.dir)");
  app.add_option("--source", source, "frame source dds|files|inline (overrides frames.source)");
  app.add_option("--frames-dir", frames_dir, "files source directory (overrides frames.directory)");
  app.add_option("--threads", threads,
                 "OpenCV threads, 0 = OpenCV's default (overrides model.threads)")
      ->check(CLI::Range(0, 256));
  app.add_option(
      "--convolution", convolution,
      "auto|opencv|fast: whose convolution runs the graphs (overrides model.convolution)");
  app.add_option("--refine-masks", refine_masks,
                 "true|false: the model's mask refiner (overrides model.refine_masks)");
  CLI11_PARSE(app, argc, argv);

  cranepick::service::GraspdConfig config;
  try {
    config = cranepick::service::LoadGraspdConfig(config_file);
    if (domain) config.domain = *domain;
    if (!model_dir.empty()) config.model_dir = model_dir;
    if (!source.empty()) config.source = cranepick::service::ParseFrameSourceKind(source);
    if (!frames_dir.empty()) config.frames_dir = frames_dir;
    if (threads) config.pipeline.threads = *threads;
    if (!convolution.empty()) {
      config.pipeline.convolution = cranepick::service::ParseConvolution(convolution);
    }
    if (refine_masks) config.pipeline.refine_masks = *refine_masks;
    if (!record_dir.empty()) {
      std::filesystem::create_directories(record_dir);
      config.record_dir = record_dir;
    }
    if (config.source == cranepick::service::FrameSourceKind::kFiles && config.frames_dir.empty()) {
      throw std::invalid_argument("the files source needs frames.directory or --frames-dir");
    }
    if (!dds_security.empty()) config.security_settings.folder = dds_security;
    config.security = cranepick::dds::DaemonSecurity(config.security_settings, "graspd");
    Log(LogPriority::kNotice,
        cranepick::dds::SecurityLogLine(config.security, config.security_settings));
  } catch (const std::exception& e) {
    Log(LogPriority::kError, e.what());
    return 2;
  }
  try {
    return Serve(config, signals);
  } catch (const std::exception& e) {
    Log(LogPriority::kError, e.what());
    cranepick::service::Notify("STATUS=failed: " + std::string(e.what()));
    return 1;
  }
}
