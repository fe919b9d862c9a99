#include "service/graspd.h"

#include <cstdio>
#include <fstream>
#include <string>

#include <malloc.h>
#include <opencv2/imgcodecs.hpp>
#include <pthread.h>
#include <unistd.h>

#include "common/clock.h"
#include "idl/topics.h"
#include "service/overlay.h"
#include "service/reply_print.h"
#include "service/systemd.h"

namespace cranepick::service {

namespace {

using Clock = std::chrono::steady_clock;

std::int64_t Nanoseconds(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

std::unique_ptr<FrameSource> MakeSource(const GraspdConfig& config) {
  switch (config.source) {
    case FrameSourceKind::kDds:
      return std::make_unique<LatestFrameSource>(config.max_frame_age, config.frame_wait);
    case FrameSourceKind::kFiles:
      return std::make_unique<FileFrameSource>(config.frames_dir, config.camera_file);
    case FrameSourceKind::kInline:
      return std::make_unique<InlineOnlySource>();
  }
  throw std::logic_error("unknown frame source");
}

std::string Describe(std::uint64_t guid, std::int64_t seq) {
  char text[64];
  std::snprintf(text, sizeof text, "guid=%016llx seq=%lld", static_cast<unsigned long long>(guid),
                static_cast<long long>(seq));
  return text;
}

/// The attach arguments of the serving loop's waitset.
enum WaitsetArgument : dds_attach_t { kRequests = 1, kFrames = 2, kStop = 3 };

/// Depth of the request reader's history: requests are taken as they arrive, so this only has to
/// hold a burst between two wake-ups of the serving loop.
constexpr int kRequestHistory = 256;
// How long stopping waits for the last replies to be acknowledged.
constexpr std::chrono::milliseconds kReplyFlushTimeout{2000};

}  // namespace

GraspServer::GraspServer(const GraspdConfig& config, detection::Pipeline& pipeline)
    : config_(config),
      pipeline_(pipeline),
      source_(MakeSource(config)),
      participant_(config.domain, config_.security ? &*config_.security : nullptr),
      request_topic_(participant_, cranepick_srv_dds__DetectGrasps_Request__desc,
                     idl::kDetectRequestTopic),
      reply_topic_(participant_, cranepick_srv_dds__DetectGrasps_Response__desc,
                   idl::kDetectReplyTopic),
      status_topic_(participant_, cranepick_msg_GraspdStatus_desc, idl::kGraspdStatusTopic),
      request_reader_(participant_, request_topic_, dds::ReliableQos(kRequestHistory)),
      reply_writer_(participant_, reply_topic_, dds::ReliableQos()),
      status_writer_(participant_, status_topic_, dds::LatestOnlyQos()),
      request_ready_(request_reader_),
      stop_(participant_),
      waitset_(participant_) {
  if (config.source == FrameSourceKind::kDds) {
    latest_ = static_cast<LatestFrameSource*>(source_.get());
    camera_ = std::make_unique<messaging::CameraSubscriber>(participant_);
    frame_ready_.emplace(camera_->reader());
    waitset_.Attach(*frame_ready_, kFrames);
  }
  waitset_.Attach(request_ready_, kRequests);
  waitset_.Attach(stop_, kStop);
}

GraspServer::~GraspServer() {
  Stop();
  try {
    Wait();
  } catch (const std::exception& e) {
    Log(LogPriority::kError, std::string("while stopping: ") + e.what());
  }
}

void GraspServer::Start() {
  started_ = Clock::now();
  running_threads_ = 2;
  const auto guarded = [this](void (GraspServer::*loop)()) {
    try {
      (this->*loop)();
    } catch (...) {
      {
        const std::lock_guard lock(failure_mutex_);
        if (!failure_) failure_ = std::current_exception();
      }
      Stop();
    }
    --running_threads_;
  };
  serve_thread_ = std::thread(guarded, &GraspServer::ServeLoop);
  work_thread_ = std::thread(guarded, &GraspServer::WorkLoop);
  // Named for top -H, perf and the fault tests (which kill graspd while its worker is on a core).
  pthread_setname_np(serve_thread_.native_handle(), "graspd-serve");
  pthread_setname_np(work_thread_.native_handle(), "graspd-worker");
}

void GraspServer::Stop() {
  {
    const std::lock_guard lock(queue_mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  queue_changed_.notify_all();
  if (latest_ != nullptr) latest_->Stop();
  try {
    stop_.Trigger();
  } catch (const dds::DdsError& e) {
    Log(LogPriority::kError, e.what());
  }
}

void GraspServer::Wait() {
  if (serve_thread_.joinable()) serve_thread_.join();
  if (work_thread_.joinable()) work_thread_.join();
  // The last replies (the request that was running, the refusals of those queued) must reach
  // their clients before the participant goes: deleting it drops what is not acknowledged yet.
  if (!reply_writer_.WaitForAcks(kReplyFlushTimeout)) {
    Log(LogPriority::kWarning, "stopping: a client did not acknowledge its reply within " +
                                   std::to_string(kReplyFlushTimeout.count()) + " ms");
  }
  const std::lock_guard lock(failure_mutex_);
  if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
}

GraspServerStats GraspServer::stats() const {
  GraspServerStats stats;
  stats.requests = requests_.load();
  stats.errors = errors_.load();
  const std::lock_guard lock(queue_mutex_);
  stats.queued = queue_.size();
  return stats;
}

bool GraspServer::WorkerHealthy() const {
  const std::int64_t busy_since = busy_since_ns_.load();
  if (busy_since == 0) return true;
  return Nanoseconds(Clock::now()) - busy_since <
         std::chrono::duration_cast<std::chrono::nanoseconds>(config_.stuck_after).count();
}

void GraspServer::ServeLoop() {
  const std::optional<std::chrono::microseconds> ping = WatchdogPingInterval();
  auto next_status = Clock::now();
  auto next_ping = Clock::now();
  bool stuck_reported = false;
  for (;;) {
    const auto now = Clock::now();
    if (now >= next_status) {
      PublishStatus("serving");
      next_status = now + config_.status_period;
    }
    if (ping && now >= next_ping) {
      if (WorkerHealthy()) {
        Notify("WATCHDOG=1");
        stuck_reported = false;
      } else if (!stuck_reported) {
        Log(LogPriority::kError, "one request has run longer than " +
                                     std::to_string(config_.stuck_after.count()) +
                                     " ms: no more watchdog pings");
        stuck_reported = true;
      }
      next_ping = now + *ping;
    }
    const auto wake = ping ? std::min(next_status, next_ping) : next_status;
    bool stop = false;
    for (const dds_attach_t triggered : waitset_.Wait(wake - Clock::now())) {
      if (triggered == kStop) stop = true;
    }
    if (stop) break;
    TakeRequests();
    if (camera_) TakeFrames();
  }

  // Stopping: whatever is queued gets an answer now rather than a timeout at the client, those
  // still in the request reader included.
  TakeRequests();
  std::deque<Job> left;
  {
    const std::lock_guard lock(queue_mutex_);
    left.swap(queue_);
  }
  for (const Job& job : left) Reject(job, "graspd is stopping");
  PublishStatus("stopping");
}

void GraspServer::TakeRequests() {
  request_reader_.TakeEach(
      [this](const cranepick_srv_dds__DetectGrasps_Request_& sample,
             const dds_sample_info_t& info) {
        Job job;
        job.guid = sample.guid;
        job.seq = sample.seq;
        job.arrival = Clock::now();
        job.client = dds::WriterParticipant(request_reader_, info.publication_handle);
        // A request that does not decode is refused at once from here, not after the requests
        // queued before it: it costs neither a queue slot nor a wait.
        try {
          job.request = messaging::DecodeRequest(sample);
        } catch (const detection::FrameError& e) {
          Reject(job, std::string("bad frame: ") + e.what());
          return;
        } catch (const std::invalid_argument& e) {
          Reject(job, std::string("bad request: ") + e.what());
          return;
        }
        std::unique_lock lock(queue_mutex_);
        if (queue_.size() >= static_cast<std::size_t>(config_.queue_limit)) {
          lock.unlock();
          Reject(job, "busy: queue full: " + std::to_string(config_.queue_limit) +
                          " requests are waiting (dds.queue_limit)");
          return;
        }
        queue_.push_back(std::move(job));
        lock.unlock();
        queue_changed_.notify_one();
      },
      64);
}

void GraspServer::TakeFrames() {
  // Decoded into the buffers of the frame before last (LatestFrameSource::TakeSpare): graspd
  // allocates no images at camera rate once the worker has let go of them.
  detection::RgbdFrame frame = latest_->TakeSpare();
  try {
    if (camera_->TakeNewestInto(frame)) {
      if (const std::optional<FrameRefusal> refusal = CheckCameraFrame(
              frame, config_.frame_id, config_.max_stamp_skew, WallClockSeconds())) {
        // Refused, not skipped: a request that finds it the newest is answered with the reason,
        // so frames from the wrong camera never stand in for the missing right ones. Logged once
        // a run of refusals by the same check, not at frame rate.
        if (refusal->check != last_frame_refusal_) {
          Log(LogPriority::kWarning, "camera/rgbd: " + refusal->reason);
        }
        last_frame_refusal_ = refusal->check;
        latest_->OfferError(refusal->reason);
        latest_->KeepSpare(std::move(frame));
        return;
      }
      last_frame_refusal_.clear();
      latest_->Offer(std::move(frame));
      return;
    }
  } catch (const detection::FrameError& e) {
    Log(LogPriority::kWarning, std::string("camera/rgbd: ") + e.what());
    latest_->OfferError(e.what());
  }
  latest_->KeepSpare(std::move(frame));
}

void GraspServer::PublishStatus(const char* state) {
  const std::string model_id = pipeline_.model_id();
  const GraspServerStats now = stats();
  cranepick_msg_GraspdStatus status{};
  status.stamp_s = WallClockSeconds();
  status.pid = static_cast<std::uint32_t>(getpid());
  status.state = const_cast<char*>(state);
  status.model_id = const_cast<char*>(model_id.c_str());
  status.frame_source = const_cast<char*>(ToString(config_.source));
  status.requests = now.requests;
  status.errors = now.errors;
  status.queued = static_cast<std::uint32_t>(now.queued);
  status.newest_frame_stamp_s = source_->NewestStamp().value_or(0.0);
  status.last_pipeline_ms = last_pipeline_ms_.load();
  status.uptime_s = MsSince(started_) / 1000.0;
  status_writer_.Write(status);
}

void GraspServer::WorkLoop() {
  bool trimmed = true;
  for (;;) {
    Job job;
    {
      std::unique_lock lock(queue_mutex_);
      const auto work = [this] { return stopping_ || !queue_.empty(); };
      if (!trimmed && !queue_changed_.wait_for(lock, config_.trim_when_idle, work)) {
        // Idle: what the last requests freed goes back to the system, so graspd's resident set
        // between requests is what it holds, not where the allocator's high water last stood
        // (docs/reliability.md, "Soak"). On this thread, so a request that arrives meanwhile
        // waits for the trim (its queue_ms) rather than for a lock inside malloc.
        lock.unlock();
        malloc_trim(0);
        lock.lock();
      }
      queue_changed_.wait(lock, work);
      if (queue_.empty()) return;  // stopping, nothing left
      job = std::move(queue_.front());
      queue_.pop_front();
    }
    const messaging::MaskEncoding masks = job.request->mask_encoding;
    messaging::DetectReply reply = Process(job);
    SendReply(job, std::move(reply), masks, true);
    trimmed = config_.trim_when_idle.count() == 0;  // 0: never
  }
}

messaging::DetectReply GraspServer::Process(const Job& job) {
  const auto start = Clock::now();
  messaging::DetectReply reply;
  reply.model_id = pipeline_.model_id();
  reply.timing.queue_ms = MsSince(job.arrival, start);
  const messaging::DetectRequest& request = *job.request;  // queued jobs always decoded
  // The watchdog counts from here: a frame read that hangs (a files source on a dead mount) is as
  // stuck as a pipeline that never returns. The DDS source's own wait is bounded by frames.wait_s,
  // which the config keeps below watchdog.stuck_after_s.
  busy_since_ns_ = Nanoseconds(start);
  struct Idle {
    std::atomic<std::int64_t>& busy;
    ~Idle() { busy = 0; }
  } idle{busy_since_ns_};
  try {
    detection::RgbdFrame frame = request.frame ? *request.frame : source_->Next();
    reply.frame_stamp_s = frame.stamp_s;
    reply.frame_id = frame.frame_id;
    const auto detect_start = Clock::now();
    reply.timing.frame_ms = MsSince(start, detect_start);
    detection::DetectOptions options;
    options.max_candidates = request.max_candidates;
    options.roi = request.roi;
    // A recorded overlay shows the masks even when the client did not ask for them.
    options.return_masks = request.return_masks || !config_.record_dir.empty();
    detection::DetectionResult result = pipeline_.Detect(frame, options);
    last_pipeline_ms_ = result.timing.total_ms;
    reply.timing.pipeline = result.timing;
    reply.foreground_fraction = result.foreground_fraction;
    reply.candidates = std::move(result.candidates);
    messaging::ReplyVerdict verdict = messaging::VerdictOn(reply.candidates);
    reply.status = verdict.status;
    reply.message = std::move(verdict.message);
    if (!config_.record_dir.empty()) Record(frame.bgr, reply);
    if (!request.return_masks) {
      for (detection::Candidate& c : reply.candidates) c.mask.release();
    }
  } catch (const detection::FrameError& e) {
    reply.status = messaging::DetectStatus::kError;
    reply.message = std::string("bad frame: ") + e.what();
  } catch (const NoFrameError& e) {
    reply.status = messaging::DetectStatus::kError;
    reply.message = e.what();
  } catch (const std::invalid_argument& e) {
    reply.status = messaging::DetectStatus::kError;
    reply.message = std::string("bad request: ") + e.what();
  } catch (const std::exception& e) {
    // Anything else is graspd's own fault; it says so and goes on serving.
    reply.status = messaging::DetectStatus::kError;
    reply.message = std::string("internal error: ") + e.what();
    Log(LogPriority::kError, Describe(job.guid, job.seq) + ": " + reply.message);
  }
  return reply;
}

void GraspServer::Record(const cv::Mat& bgr, const messaging::DetectReply& reply) {
  char name[32];
  std::snprintf(name, sizeof name, "request-%06llu", static_cast<unsigned long long>(++recorded_));
  const std::filesystem::path base = config_.record_dir / name;
  try {
    if (!cv::imwrite(base.string() + ".png", DrawDetections(bgr, reply))) {
      throw std::runtime_error("cannot write " + base.string() + ".png");
    }
    std::ofstream json(base.string() + ".json");
    json << ReplyJson(reply).dump(1) << "\n";
    if (!json) throw std::runtime_error("cannot write " + base.string() + ".json");
  } catch (const std::exception& e) {
    // A full disk must not stop detection: the reply goes out, the loss is logged.
    Log(LogPriority::kWarning, std::string("record: ") + e.what());
  }
}

void GraspServer::Reject(const Job& job, const std::string& message) {
  messaging::DetectReply reply;
  reply.status = messaging::DetectStatus::kError;
  reply.message = message;
  reply.model_id = pipeline_.model_id();
  reply.timing.queue_ms = MsSince(job.arrival);
  SendReply(job, std::move(reply), messaging::MaskEncoding::kRle, false);
}

void GraspServer::SendReply(const Job& job, messaging::DetectReply reply,
                            messaging::MaskEncoding masks, bool wait_for_match) {
  reply.guid = job.guid;
  reply.seq = job.seq;
  // A reply written before the client's reader matched the reply writer would be lost
  // (volatile), so wait for it as rmw_cyclonedds does.
  if (wait_for_match && job.client) {
    const auto deadline = Clock::now() + config_.reply_match_timeout;
    while (!reply_matches_.Contains(*job.client) && Clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    if (!reply_matches_.Contains(*job.client)) {
      Log(LogPriority::kWarning,
          Describe(job.guid, job.seq) +
              ": the client's reply reader has not matched; replying anyway");
    }
  }
  const auto encode_start = Clock::now();
  messaging::EncodedReply encoded(reply, masks);
  encoded.SetReplyTiming(MsSince(encode_start), MsSince(job.arrival));
  reply_writer_.Write(encoded.sample());
  ++requests_;
  if (reply.status == messaging::DetectStatus::kError) ++errors_;
  char summary[160];
  std::snprintf(summary, sizeof summary, ": %s, %zu candidates, pipeline %.1f ms, total %.1f ms",
                ToString(reply.status), reply.candidates.size(), reply.timing.pipeline.total_ms,
                encoded.sample().timing.service_ms);
  Log(reply.status == messaging::DetectStatus::kError ? LogPriority::kWarning : LogPriority::kInfo,
      Describe(job.guid, job.seq) + summary +
          (reply.status == messaging::DetectStatus::kError ? ": " + reply.message : std::string()));
}

}  // namespace cranepick::service
