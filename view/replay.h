#pragma once

/// @file
/// A recorded run into the page (`crane-view --replay DIR`): graspd's `--record` folder holds,
/// for every request, request-NNNNNN.png (the frame with graspd's drawing over it) and
/// request-NNNNNN.json (the reply, docs/service.md). They are played into the ViewModel in order,
/// one every period, from the start again after the last.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "messaging/messages.h"
#include "view/view_model.h"

namespace cranepick::view {

/// A reply as graspd records it (its ReplyJson). Throws std::runtime_error naming the file and
/// the field when the file is not such a record.
messaging::DetectReply ReadRecordedReply(const std::filesystem::path& file);

class Replay {
 public:
  /// Lists the records of `folder`; throws std::runtime_error when it holds none.
  Replay(const std::filesystem::path& folder, ViewModel& model, std::chrono::milliseconds period);
  ~Replay();
  Replay(const Replay&) = delete;
  Replay& operator=(const Replay&) = delete;

  std::size_t records() const { return jsons_.size(); }
  /// Records played so far (every loop counted).
  std::uint64_t played() const { return played_.load(); }

 private:
  void Loop();

  std::vector<std::filesystem::path> jsons_;
  ViewModel& model_;
  const std::chrono::milliseconds period_;
  std::atomic<bool> running_{true};
  std::atomic<std::uint64_t> played_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  std::thread thread_;
};

}  // namespace cranepick::view
