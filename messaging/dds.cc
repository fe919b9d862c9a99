#include "messaging/dds.h"

#include <algorithm>
#include <cstring>
#include <memory>

#include <dds/ddsi/ddsi_serdata.h>

namespace cranepick::dds {

DdsError::DdsError(const std::string& call, dds_return_t code)
    : std::runtime_error(call + ": " + dds_strretcode(code)), code_(code) {}

DdsError::DdsError(const std::string& call, const std::string& problem)
    : std::runtime_error(call + ": " + problem), code_(DDS_RETCODE_ERROR) {}

dds_return_t Check(dds_return_t rc, std::string_view call) {
  if (rc < 0) throw DdsError(std::string(call), rc);
  return rc;
}

Qos::Qos() : qos_(dds_create_qos()) {
  if (qos_ == nullptr) throw DdsError("dds_create_qos()", DDS_RETCODE_OUT_OF_RESOURCES);
}

Qos::~Qos() {
  if (qos_ != nullptr) dds_delete_qos(qos_);
}

Qos::Qos(const Qos& other) : Qos() { Check(dds_copy_qos(qos_, other.qos_), "dds_copy_qos()"); }

Qos& Qos::operator=(const Qos& other) {
  if (this != &other) Check(dds_copy_qos(qos_, other.qos_), "dds_copy_qos()");
  return *this;
}

Qos::Qos(Qos&& other) noexcept : qos_(std::exchange(other.qos_, nullptr)) {}

Qos& Qos::operator=(Qos&& other) noexcept {
  std::swap(qos_, other.qos_);
  return *this;
}

namespace {

/// XCDR1, as ROS 2's rmw_cyclonedds writes (encapsulation CDR_LE); every cranepick type is @final,
/// so XCDR1 can carry it.
void UseXcdr1(const Qos& qos) {
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos.get(), 1, xcdr1);
}

}  // namespace

Qos ReliableQos(int depth) {
  if (depth < 1)
    throw std::invalid_argument("ReliableQos: depth " + std::to_string(depth) + " < 1");
  Qos qos;
  dds_qset_reliability(qos.get(), DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(qos.get(), DDS_DURABILITY_VOLATILE);
  UseXcdr1(qos);
  return qos;
}

Qos LatestOnlyQos() {
  Qos qos;
  dds_qset_reliability(qos.get(), DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(qos.get(), DDS_DURABILITY_VOLATILE);
  UseXcdr1(qos);
  return qos;
}

Entity::Entity(dds_entity_t handle, std::string_view call) : handle_(handle) {
  if (handle_ < 0) {
    const dds_return_t code = handle_;
    handle_ = 0;
    throw DdsError(std::string(call), code);
  }
}

Entity::~Entity() { Reset(); }

Entity::Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}

Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    Reset();
    handle_ = std::exchange(other.handle_, 0);
  }
  return *this;
}

void Entity::Reset() noexcept {
  // A child whose participant went first is already gone (DDS_RETCODE_BAD_PARAMETER): harmless.
  if (handle_ > 0) dds_delete(handle_);
  handle_ = 0;
}

namespace {

dds_entity_t CreateParticipant(dds_domainid_t domain, const ParticipantSecurity* security) {
  // ROS 2 allows 0…232 (UDP ports 7400 + 250·domain must fit); Cyclone checks the rest.
  if (domain > 232) {
    throw DdsError("dds_create_participant(domain " + std::to_string(domain) + ")",
                   "domain id out of range 0…232");
  }
  if (security == nullptr) return dds_create_participant(domain, nullptr, nullptr);
  const std::unique_ptr<dds_qos_t, decltype(&dds_delete_qos)> qos(dds_create_qos(),
                                                                  &dds_delete_qos);
  security->Apply(qos.get());
  return dds_create_participant(domain, qos.get(), nullptr);
}

}  // namespace

Participant::Participant(dds_domainid_t domain, const ParticipantSecurity* security)
    : Entity(CreateParticipant(domain, security),
             "dds_create_participant(domain " + std::to_string(domain) +
                 (security != nullptr ? ", DDS Security " + security->identity().subject : "") +
                 ")"),
      domain_(domain) {}

Topic::Topic(const Participant& participant, const dds_topic_descriptor_t& descriptor,
             const std::string& name)
    : Entity(dds_create_topic(participant.handle(), &descriptor, name.c_str(), nullptr, nullptr),
             "dds_create_topic(" + name + ")"),
      name_(name) {}

bool WaitForMatch(dds_entity_t entity, dds_status_id_t matched_status, std::uint32_t count,
                  std::chrono::milliseconds timeout) {
  const bool publication = matched_status == DDS_PUBLICATION_MATCHED_STATUS_ID;
  const auto current = [&]() -> std::uint32_t {
    if (publication) {
      dds_publication_matched_status_t status{};
      Check(dds_get_publication_matched_status(entity, &status),
            "dds_get_publication_matched_status");
      return status.current_count;
    }
    dds_subscription_matched_status_t status{};
    Check(dds_get_subscription_matched_status(entity, &status),
          "dds_get_subscription_matched_status");
    return status.current_count;
  };
  if (current() >= count) return true;  // the common case costs no waitset
  const dds_entity_t participant = Check(dds_get_participant(entity), "dds_get_participant");
  Check(dds_set_status_mask(entity, static_cast<std::uint32_t>(1u << matched_status)),
        "dds_set_status_mask(matched)");
  const Entity waitset(dds_create_waitset(participant), "dds_create_waitset");
  Check(dds_waitset_attach(waitset.handle(), entity, 0), "dds_waitset_attach(matched)");
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (current() < count) {
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds::zero()) return false;
    dds_attach_t triggered = 0;
    Check(dds_waitset_wait(waitset.handle(), &triggered, 1,
                           std::chrono::duration_cast<std::chrono::nanoseconds>(left).count()),
          "dds_waitset_wait(matched)");
  }
  return true;
}

std::vector<SerializedSample> TakeSerializedSamples(dds_entity_t reader,
                                                    const std::string& topic_name, int max) {
  std::vector<ddsi_serdata*> serdata(static_cast<std::size_t>(max), nullptr);
  std::vector<dds_sample_info_t> infos(static_cast<std::size_t>(max));
  const dds_return_t n = Check(dds_takecdr(reader, serdata.data(), static_cast<std::uint32_t>(max),
                                           infos.data(), DDS_ANY_STATE),
                               "dds_takecdr(" + topic_name + ")");
  std::vector<SerializedSample> samples;
  for (dds_return_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (infos[k].valid_data) {
      SerializedSample sample;
      sample.bytes.resize(ddsi_serdata_size(serdata[k]));
      ddsi_serdata_to_ser(serdata[k], 0, sample.bytes.size(), sample.bytes.data());
      sample.info = infos[k];
      samples.push_back(std::move(sample));
    }
    ddsi_serdata_unref(serdata[k]);
  }
  return samples;
}

std::optional<dds_guid_t> WriterParticipant(const Entity& reader,
                                            dds_instance_handle_t publication) {
  dds_builtintopic_endpoint_t* endpoint =
      dds_get_matched_publication_data(reader.handle(), publication);
  if (endpoint == nullptr) return std::nullopt;
  const dds_guid_t participant = endpoint->participant_key;
  dds_builtintopic_free_endpoint(endpoint);
  return participant;
}

bool MatchedParticipants::Contains(const dds_guid_t& participant) {
  const std::lock_guard lock(mutex_);
  dds_publication_matched_status_t status{};
  Check(dds_get_publication_matched_status(writer_, &status), "dds_get_publication_matched_status");
  // A reader that matched or unmatched since the last read changes total_count or current_count.
  const std::pair counts{status.total_count, status.current_count};
  if (counts != counts_) {
    std::vector<dds_instance_handle_t> readers(64);
    for (;;) {
      const auto n = static_cast<std::size_t>(
          Check(dds_get_matched_subscriptions(writer_, readers.data(), readers.size()),
                "dds_get_matched_subscriptions"));
      const bool complete = n <= readers.size();
      readers.resize(n);
      if (complete) break;
    }
    participants_.clear();
    for (const dds_instance_handle_t handle : readers) {
      dds_builtintopic_endpoint_t* endpoint = dds_get_matched_subscription_data(writer_, handle);
      if (endpoint == nullptr) continue;  // unmatched meanwhile: the counts differ next time
      participants_.push_back(endpoint->participant_key);
      dds_builtintopic_free_endpoint(endpoint);
    }
    counts_ = counts;
  }
  return std::any_of(participants_.begin(), participants_.end(), [&](const dds_guid_t& p) {
    return std::memcmp(p.v, participant.v, sizeof participant.v) == 0;
  });
}

ReadCondition::ReadCondition(const Entity& reader)
    : Entity(dds_create_readcondition(reader.handle(), DDS_ANY_STATE), "dds_create_readcondition") {
}

GuardCondition::GuardCondition(const Participant& participant)
    : Entity(dds_create_guardcondition(participant.handle()), "dds_create_guardcondition") {}

void GuardCondition::Trigger() const {
  Check(dds_set_guardcondition(handle(), true), "dds_set_guardcondition(true)");
}

void GuardCondition::Reset() const {
  Check(dds_set_guardcondition(handle(), false), "dds_set_guardcondition(false)");
}

bool GuardCondition::Triggered() const {
  bool triggered = false;
  Check(dds_read_guardcondition(handle(), &triggered), "dds_read_guardcondition");
  return triggered;
}

WaitSet::WaitSet(const Participant& participant)
    : Entity(dds_create_waitset(participant.handle()), "dds_create_waitset") {}

void WaitSet::Attach(const Entity& condition, dds_attach_t argument) const {
  Check(dds_waitset_attach(handle(), condition.handle(), argument), "dds_waitset_attach");
}

void WaitSet::Detach(const Entity& condition) const {
  Check(dds_waitset_detach(handle(), condition.handle()), "dds_waitset_detach");
}

std::vector<dds_attach_t> WaitSet::Wait(std::chrono::nanoseconds timeout) const {
  // Cyclone refuses a negative timeout (DDS_RETCODE_BAD_PARAMETER); a deadline already past
  // means a poll.
  timeout = std::max(timeout, std::chrono::nanoseconds::zero());
  std::vector<dds_attach_t> triggered(16);
  const dds_return_t n =
      Check(dds_waitset_wait(handle(), triggered.data(), triggered.size(), timeout.count()),
            "dds_waitset_wait");
  triggered.resize(std::min(static_cast<std::size_t>(n), triggered.size()));
  return triggered;
}

}  // namespace cranepick::dds
