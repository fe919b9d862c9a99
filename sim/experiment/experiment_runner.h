#pragma once

/// @file
/// `crane-sim run`: the paper's picking experiment (§5.3, Table 3) closed-loop on this machine.
/// It starts the binaries systemd would run on the crane PC, as separate processes over loopback
/// DDS and Modbus/TCP: one `graspd` for the whole experiment, and per run a `crane-sim world`
/// (the PLC, the hydraulic crane, the pile and the ceiling camera) and a `crane-sequencer` that
/// picks until graspd finds no grasp. The world's event lines are the ground truth of each attempt.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "common/install_paths.h"
#include "sim/experiment/experiment.h"

namespace cranepick::sim {

/// Everything `crane-sim run` needs; paths relative to the working directory.
struct ExperimentOptions {
  int runs = 12;
  int max_logs = 7;
  int min_logs = 0;        ///< 0: max(1, max_logs − 3); each run draws its count in [min, max]
  std::uint64_t seed = 1;  ///< run r uses pile seed `seed · 1000 + r` (PileSeed)
  double speed = 10.0;     ///< simulated seconds per wall second (world and sequencer together)
  bool sanity_checks = true;
  double frame_rate_hz = 0.5;        ///< camera frames per simulated second
  double run_timeout_s = 1200.0;     ///< wall-clock limit of one run
  int domain = -1;                   ///< DDS domain; −1: derived from the process id (1…200)
  std::filesystem::path out;         ///< report folder, created (must not hold a report already)
  std::filesystem::path crane_sim;   ///< this binary (for `crane-sim world`)
  std::filesystem::path graspd;      ///< the graspd binary
  std::filesystem::path sequencer;   ///< the crane-sequencer binary
  std::filesystem::path crane_view;  ///< the crane-view binary (with view_port)
  /// crane-view's port on 127.0.0.1 for the whole experiment (docs/view.md); −1: none. 0: any free.
  int view_port = -1;
  std::filesystem::path view_config = cranepick::DefaultConfig("view.yaml");
  std::filesystem::path crane_config = cranepick::DefaultConfig("crane.yaml");
  std::filesystem::path camera_config = cranepick::DefaultConfig("camera.yaml");
  std::filesystem::path sequencer_config = cranepick::DefaultConfig("sequencer.yaml");
  std::filesystem::path graspd_config = cranepick::DefaultConfig("graspd.yaml");
  std::filesystem::path model_dir = cranepick::DefaultModelDir();
  std::string cyclonedds_uri;  ///< passed to every child; must be set (loopback profile)
  /// A cranepick-pki site folder: graspd, the sequencer and the world join the domain as its
  /// participants `graspd`, `sequencer` and `world`. Empty: no DDS Security.
  std::filesystem::path dds_security_site;
  /// Set by a signal handler: the experiment stops its children and throws. May be null.
  const std::atomic<bool>* stop = nullptr;
};

/// Runs the experiment and returns its records, calling `progress` with one line per event
/// worth telling (process start, each attempt, each run's end). Throws std::runtime_error naming
/// the process and its log when a process cannot start or dies; children are stopped either way.
std::vector<RunRecord> RunExperiment(const ExperimentOptions& options,
                                     const std::function<void(const std::string&)>& progress);

/// The pile sizes of the runs: deterministic from the seed, each in [min_logs, max_logs].
std::vector<int> PileSizes(const ExperimentOptions& options);

/// The pile seed (`crane-sim world --seed`) of run `run` (0-based) of an experiment with `seed`.
std::uint64_t PileSeed(std::uint64_t seed, int run);

}  // namespace cranepick::sim
