// dds-inject: a rogue detection server for the DDS Security tests (tests/security/): it joins a
// domain, with an identity or without, and answers every detection request it sees with a forged
// reply (status OK, one passed candidate of score 0.999, message "INJECTED BY dds-inject"). A
// client that acts on that reply would move the crane to a grasp nobody detected.
//
//   dds-inject --domain N --seconds S [--dds-security DIR]
//
// Exit status: 0 after S seconds or at SIGTERM/SIGINT (the tests stop it once their client has
// its answer), 3 when security refuses one of its topics, readers or writers, 4 when it refuses
// the participant. It prints how many forged replies it wrote, either way.

#include <chrono>
#include <csignal>
#include <cstdio>
#include <optional>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "cranepick_idl/DetectGrasps.h"
#include "idl/topics.h"
#include "messaging/dds.h"
#include "messaging/messages.h"

namespace dds = cranepick::dds;
namespace messaging = cranepick::messaging;

namespace {

volatile std::sig_atomic_t stop_requested = 0;

extern "C" void RequestStop(int /*signal*/) { stop_requested = 1; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dds-inject: forged detection replies (DDS Security tests)"};
  std::uint32_t domain = 0;
  double seconds = 10.0;
  std::string folder;
  app.add_option("--domain", domain)->check(CLI::Range(0, 232));
  app.add_option("--seconds", seconds)->check(CLI::Range(0.1, 600.0));
  app.add_option("--dds-security", folder);
  CLI11_PARSE(app, argc, argv);

  std::optional<dds::ParticipantSecurity> security;
  std::optional<dds::Participant> participant;
  try {
    if (!folder.empty()) security = dds::ParticipantSecurity::FromFolder(folder);
    participant.emplace(domain, security ? &*security : nullptr);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds-inject: participant refused: %s\n", e.what());
    return 4;
  }
  try {
    const dds::Topic request_topic(*participant, cranepick_srv_dds__DetectGrasps_Request__desc,
                                   cranepick::idl::kDetectRequestTopic);
    const dds::Topic reply_topic(*participant, cranepick_srv_dds__DetectGrasps_Response__desc,
                                 cranepick::idl::kDetectReplyTopic);
    const dds::Reader<cranepick_srv_dds__DetectGrasps_Request_> requests(
        *participant, request_topic, dds::ReliableQos(64));
    std::optional<dds::Writer<cranepick_srv_dds__DetectGrasps_Response_>> replies;
    try {
      replies.emplace(*participant, reply_topic, dds::ReliableQos());
    } catch (const dds::DdsError& e) {
      std::fprintf(stderr, "dds-inject: writer refused: %s\n", e.what());
      return 3;
    }
    std::fprintf(stderr, "dds-inject: answering detection requests for %.1f s\n", seconds);
    std::signal(SIGTERM, RequestStop);
    std::signal(SIGINT, RequestStop);
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    int injected = 0;
    while (stop_requested == 0 && std::chrono::steady_clock::now() < end) {
      requests.TakeEach(
          [&](const cranepick_srv_dds__DetectGrasps_Request_& sample, const dds_sample_info_t&) {
            messaging::DetectReply reply;
            reply.guid = sample.guid;
            reply.seq = sample.seq;
            reply.status = messaging::DetectStatus::kOk;
            reply.message = "INJECTED BY dds-inject";
            reply.model_id = "forged";
            cranepick::detection::Candidate forged;
            forged.rect = {320.0, 240.0, 40.0, 20.0, 0.0};
            forged.score = 0.999;
            forged.passed = true;
            reply.candidates.push_back(forged);
            const messaging::EncodedReply encoded(reply, messaging::MaskEncoding::kRle);
            replies->Write(encoded.sample());
            ++injected;
          });
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    std::fprintf(stderr, "dds-inject: %d forged replies written\n", injected);
  } catch (const dds::DdsError& e) {
    std::fprintf(stderr, "dds-inject: %s\n", e.what());
    return 3;
  }
  return 0;
}
