#pragma once

/// @file
/// Thin RAII wrappers over the Cyclone DDS C API (0.10), as its `examples/roundtrip` uses it:
/// every entity call is checked and a failure throws DdsError naming the call, its argument and
/// `dds_strretcode`; waitsets run on the program's own threads (no listeners), with a guard
/// condition to wake them for shutdown; deleting the participant tears down everything below it.
///
/// The C sample types come from `cranepick_idl` (idlc); Reader<T> and Writer<T> take the C type
/// and its topic descriptor. The QoS that cranepick uses (DESIGN.md §3, docs/service.md) are the
/// factories ReliableQos() and LatestOnlyQos().

#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <dds/dds.h>

#include "messaging/dds_security.h"

namespace cranepick::dds {

/// A failed Cyclone DDS call. what() reads "<call>(<argument>): <dds_strretcode>".
class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& call, dds_return_t code);
  DdsError(const std::string& call, const std::string& problem);

  /// The Cyclone return code (DDS_RETCODE_*), DDS_RETCODE_ERROR for problems without one.
  dds_return_t code() const { return code_; }

 private:
  dds_return_t code_;
};

/// Returns `rc` when it is not negative, else throws DdsError naming `call`.
dds_return_t Check(dds_return_t rc, std::string_view call);

/// An owned dds_qos_t. Value type (copies duplicate the policies).
class Qos {
 public:
  /// Cyclone's defaults (every policy unset).
  Qos();
  ~Qos();
  Qos(const Qos& other);
  Qos& operator=(const Qos& other);
  Qos(Qos&& other) noexcept;
  Qos& operator=(Qos&& other) noexcept;

  dds_qos_t* get() const { return qos_; }

 private:
  dds_qos_t* qos_;
};

/// Reliable, keep-last `depth`, volatile: the detection service and the event topics
/// (DESIGN.md §3). Samples a reader has not taken when `depth` newer ones arrive are dropped, so
/// `depth` bounds the requests or events one reader may have outstanding.
Qos ReliableQos(int depth = 16);
/// Reliable, keep-last 1, volatile: streams where only the newest sample matters (camera frames,
/// status). Reliable rather than best-effort because a 640×480 frame travels as some 1600
/// fragments and best-effort loses the whole frame with any one of them; keep-last 1 on both
/// sides means a slow reader never holds the writer back, it just sees the newest frame.
Qos LatestOnlyQos();

/// An owned entity handle; dds_delete on destruction. Movable, non-copyable.
class Entity {
 public:
  Entity() = default;
  /// Takes ownership of `handle`, throwing DdsError naming `call` when it is an error code.
  Entity(dds_entity_t handle, std::string_view call);
  ~Entity();
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& other) noexcept;
  Entity& operator=(Entity&& other) noexcept;

  dds_entity_t handle() const { return handle_; }

 private:
  void Reset() noexcept;

  dds_entity_t handle_ = 0;
};

/// A domain participant. Everything created from it dies with it.
class Participant final : public Entity {
 public:
  /// Joins DDS domain `domain` (0…232) with the configuration of CYCLONEDDS_URI; with DDS
  /// Security when `security` is given (messaging/dds_security.h). Throws DdsError.
  explicit Participant(dds_domainid_t domain, const ParticipantSecurity* security = nullptr);

  dds_domainid_t domain() const { return domain_; }

 private:
  dds_domainid_t domain_;
};

/// A topic of one C sample type.
class Topic final : public Entity {
 public:
  Topic(const Participant& participant, const dds_topic_descriptor_t& descriptor,
        const std::string& name);

  const std::string& name() const { return name_; }

 private:
  std::string name_;
};

/// Waits on the status condition of `entity` until the publication- or subscription-matched
/// count reaches `count` or `timeout` passes; returns whether it did.
bool WaitForMatch(dds_entity_t entity, dds_status_id_t matched_status, std::uint32_t count,
                  std::chrono::milliseconds timeout);

/// A data writer of C sample type T.
template <typename T>
class Writer final : public Entity {
 public:
  Writer(const Participant& participant, const Topic& topic, const Qos& qos)
      : Entity(dds_create_writer(participant.handle(), topic.handle(), qos.get(), nullptr),
               "dds_create_writer(" + topic.name() + ")"),
        topic_name_(topic.name()) {}

  /// Publishes one sample (blocks at most the reliability max_blocking_time when the history of
  /// a reliable writer is full).
  void Write(const T& sample) const {
    Check(dds_write(handle(), &sample), "dds_write(" + topic_name_ + ")");
  }

  /// Readers currently matched.
  std::uint32_t MatchedReaders() const {
    dds_publication_matched_status_t status{};
    Check(dds_get_publication_matched_status(handle(), &status),
          "dds_get_publication_matched_status(" + topic_name_ + ")");
    return status.current_count;
  }
  /// Waits until at least `count` readers match; returns false after `timeout`.
  bool WaitForReaders(std::uint32_t count, std::chrono::milliseconds timeout) const {
    return WaitForMatch(handle(), DDS_PUBLICATION_MATCHED_STATUS_ID, count, timeout);
  }

  /// Waits until every matched reliable reader has acknowledged every sample written so far;
  /// false after `timeout` (a reader gone without unmatching, a stalled peer).
  bool WaitForAcks(std::chrono::milliseconds timeout) const {
    return dds_wait_for_acks(handle(), DDS_MSECS(timeout.count())) == DDS_RETCODE_OK;
  }

  const std::string& topic_name() const { return topic_name_; }

 private:
  std::string topic_name_;
};

/// The raw bytes of one received sample as it travelled: CDR encapsulation header (4 bytes),
/// then the XCDR body.
struct SerializedSample {
  std::vector<std::uint8_t> bytes;
  dds_sample_info_t info{};
};

/// A data reader of C sample type T.
template <typename T>
class Reader final : public Entity {
 public:
  Reader(const Participant& participant, const Topic& topic, const Qos& qos)
      : Entity(dds_create_reader(participant.handle(), topic.handle(), qos.get(), nullptr),
               "dds_create_reader(" + topic.name() + ")"),
        topic_name_(topic.name()) {}

  /// Takes up to `max` samples and calls `visit(sample, info)` for each valid one (samples
  /// without data, such as disposals, are skipped). The samples are Cyclone's loan: valid only
  /// during the call. Returns the number of valid samples.
  int TakeEach(const std::function<void(const T&, const dds_sample_info_t&)>& visit,
               int max = 32) const {
    std::vector<void*> samples(static_cast<std::size_t>(max), nullptr);
    std::vector<dds_sample_info_t> infos(static_cast<std::size_t>(max));
    const dds_return_t n =
        Check(dds_take(handle(), samples.data(), infos.data(), static_cast<std::size_t>(max),
                       static_cast<std::uint32_t>(max)),
              "dds_take(" + topic_name_ + ")");
    int valid = 0;
    try {
      for (dds_return_t i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>(i);
        if (!infos[k].valid_data) continue;
        visit(*static_cast<const T*>(samples[k]), infos[k]);
        ++valid;
      }
    } catch (...) {
      dds_return_loan(handle(), samples.data(), n);
      throw;
    }
    if (n > 0) {
      Check(dds_return_loan(handle(), samples.data(), n), "dds_return_loan(" + topic_name_ + ")");
    }
    return valid;
  }

  /// Takes up to `max` samples as their serialized bytes (dds_takecdr), for checking the wire
  /// layout.
  std::vector<SerializedSample> TakeSerialized(int max = 32) const;

  /// Writers currently matched.
  std::uint32_t MatchedWriters() const {
    dds_subscription_matched_status_t status{};
    Check(dds_get_subscription_matched_status(handle(), &status),
          "dds_get_subscription_matched_status(" + topic_name_ + ")");
    return status.current_count;
  }
  /// Waits until at least `count` writers match; returns false after `timeout`.
  bool WaitForWriters(std::uint32_t count, std::chrono::milliseconds timeout) const {
    return WaitForMatch(handle(), DDS_SUBSCRIPTION_MATCHED_STATUS_ID, count, timeout);
  }

  const std::string& topic_name() const { return topic_name_; }

 private:
  std::string topic_name_;
};

/// dds_takecdr on `reader`: the serialized samples (valid data only).
std::vector<SerializedSample> TakeSerializedSamples(dds_entity_t reader,
                                                    const std::string& topic_name, int max);

template <typename T>
std::vector<SerializedSample> Reader<T>::TakeSerialized(int max) const {
  return TakeSerializedSamples(handle(), topic_name_, max);
}

/// The participant of writer `publication` (a dds_sample_info_t::publication_handle) as matched
/// by `reader`; nullopt when it is not (or no longer) matched.
std::optional<dds_guid_t> WriterParticipant(const Entity& reader,
                                            dds_instance_handle_t publication);
/// The participants whose readers `writer` has matched: whether a reply written now reaches a
/// client (ROS 2 rmw_cyclonedds checks the same before replying). The matched readers' data is
/// read again only when the writer's match counts have changed since the last question, so a
/// server that asks before every reply pays one status read (the full query cost 0.03 ms a reply,
/// docs/benchmarks.md). Thread-safe.
class MatchedParticipants {
 public:
  explicit MatchedParticipants(const Entity& writer) : writer_(writer.handle()) {}

  /// Whether a reader of participant `participant` is matched now.
  bool Contains(const dds_guid_t& participant);

 private:
  dds_entity_t writer_;
  std::mutex mutex_;
  std::optional<std::pair<std::uint32_t, std::uint32_t>> counts_;  // total, current when read
  std::vector<dds_guid_t> participants_;
};

/// A read condition that triggers while `reader` holds samples not yet taken.
class ReadCondition final : public Entity {
 public:
  explicit ReadCondition(const Entity& reader);
};

/// A guard condition: a condition that the program triggers itself, from any thread, to wake a
/// waitset (shutdown, new work). Not for signal handlers: graspd reads signals through a
/// signalfd on its own thread and triggers from there.
class GuardCondition final : public Entity {
 public:
  explicit GuardCondition(const Participant& participant);

  void Trigger() const;
  void Reset() const;
  bool Triggered() const;
};

/// A waitset. Attach conditions (or entities) with an argument that Wait() returns for each
/// triggered one.
class WaitSet final : public Entity {
 public:
  explicit WaitSet(const Participant& participant);

  void Attach(const Entity& condition, dds_attach_t argument) const;
  void Detach(const Entity& condition) const;
  /// Blocks until at least one attached condition triggers or `timeout` passes (≤ 0: only looks);
  /// returns the arguments of the triggered ones (empty on timeout).
  std::vector<dds_attach_t> Wait(std::chrono::nanoseconds timeout) const;
};

}  // namespace cranepick::dds
