#pragma once

/// @file
/// graspd's server: answers detection requests over DDS (DESIGN.md §3) with one
/// detection::Pipeline, on two threads of its own:
///
/// - the serving loop waits on a DDS waitset (request reader, camera reader, a guard condition
///   for shutdown), takes every request as soon as it arrives into a FIFO queue (so none is lost
///   while the pipeline is busy), keeps the newest camera frame, publishes graspd/status
///   periodically and pings the systemd watchdog while the worker is healthy;
/// - the worker takes requests from the queue one at a time (the pipeline is single-caller),
///   fetches the frame, runs the pipeline and writes the reply with the request's guid and seq,
///   after checking that the reply writer matched a reader of the requesting participant.
///
/// Every request gets a reply: OK, NO_GRASP (no candidate passed), or ERROR naming the problem
/// (bad frame, bad request, no fresh frame, queue full, stopping). docs/service.md has the
/// decisions.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "cranepick_idl/DetectGrasps.h"
#include "cranepick_idl/GraspdStatus.h"
#include "detection/pipeline.h"
#include "messaging/camera_topic.h"
#include "messaging/dds.h"
#include "messaging/messages.h"
#include "service/frame_source.h"
#include "service/graspd_config.h"

namespace cranepick::service {

/// Counters of a running server.
struct GraspServerStats {
  std::uint64_t requests = 0;  ///< replies written
  std::uint64_t errors = 0;    ///< of which ERROR
  std::size_t queued = 0;      ///< requests waiting now
};

class GraspServer final {
 public:
  /// Joins DDS domain `config.domain` and creates every entity; serves nothing until Start().
  /// `pipeline` must outlive the server. Throws dds::DdsError, or std::runtime_error for a
  /// files source without pairs.
  GraspServer(const GraspdConfig& config, detection::Pipeline& pipeline);
  /// Stop() and Wait().
  ~GraspServer();
  GraspServer(const GraspServer&) = delete;
  GraspServer& operator=(const GraspServer&) = delete;

  /// Starts the serving loop and the worker.
  void Start();
  /// From any thread: the serving loop ends, queued requests are answered ERROR "graspd is
  /// stopping", the request in progress is finished and answered.
  void Stop();
  /// Joins both threads. Rethrows the exception that ended the serving loop or the worker, if one
  /// did (a failing DDS call).
  void Wait();
  /// False once a thread has ended (after Stop(), or after a fatal error).
  bool Running() const { return running_threads_.load() == 2; }

  GraspServerStats stats() const;

 private:
  struct Job {
    std::uint64_t guid = 0;
    std::int64_t seq = 0;
    std::optional<dds_guid_t> client;  // the requesting participant
    std::chrono::steady_clock::time_point arrival;
    /// nullopt only for a request refused before it was decoded (it is never queued).
    std::optional<messaging::DetectRequest> request;
  };

  void ServeLoop();
  void WorkLoop();
  void TakeRequests();
  void TakeFrames();
  void PublishStatus(const char* state);
  messaging::DetectReply Process(const Job& job);
  /// Writes the overlay and the reply of one detection into config_.record_dir.
  void Record(const cv::Mat& bgr, const messaging::DetectReply& reply);
  void SendReply(const Job& job, messaging::DetectReply reply, messaging::MaskEncoding masks,
                 bool wait_for_match);
  void Reject(const Job& job, const std::string& message);
  bool WorkerHealthy() const;

  GraspdConfig config_;
  detection::Pipeline& pipeline_;
  std::unique_ptr<FrameSource> source_;
  LatestFrameSource* latest_ = nullptr;  // source_ when it is the dds source

  dds::Participant participant_;
  dds::Topic request_topic_;
  dds::Topic reply_topic_;
  dds::Topic status_topic_;
  dds::Reader<cranepick_srv_dds__DetectGrasps_Request_> request_reader_;
  dds::Writer<cranepick_srv_dds__DetectGrasps_Response_> reply_writer_;
  dds::MatchedParticipants reply_matches_{reply_writer_};
  dds::Writer<cranepick_msg_GraspdStatus> status_writer_;
  std::unique_ptr<messaging::CameraSubscriber> camera_;
  dds::ReadCondition request_ready_;
  std::optional<dds::ReadCondition> frame_ready_;
  dds::GuardCondition stop_;
  dds::WaitSet waitset_;

  std::string last_frame_refusal_;  // the check of the last refused frame; serving thread only
  mutable std::mutex queue_mutex_;
  std::condition_variable queue_changed_;
  std::deque<Job> queue_;
  bool stopping_ = false;  // guarded by queue_mutex_

  std::atomic<std::uint64_t> requests_{0};
  std::uint64_t recorded_ = 0;  // worker thread only
  std::atomic<std::uint64_t> errors_{0};
  std::atomic<double> last_pipeline_ms_{0.0};
  std::atomic<std::int64_t> busy_since_ns_{0};  // steady clock; 0 while idle
  std::chrono::steady_clock::time_point started_;

  std::atomic<int> running_threads_{0};
  std::thread serve_thread_;
  std::thread work_thread_;
  std::mutex failure_mutex_;
  std::exception_ptr failure_;
};

}  // namespace cranepick::service
