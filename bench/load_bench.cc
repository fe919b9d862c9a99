// load-bench: many detect clients at once against one graspd over loopback DDS, valid and
// malformed requests mixed (issue 19 item 4; docs/reliability.md "Load").
//
//   CYCLONEDDS_URI=file://$PWD/deploy/cyclonedds/loopback.xml build/bin/load-bench
//       [--clients 16] [--requests 6] [--malformed-every 3] [--domain 97]
//
// Each client is a participant of its own with a raw request writer and reply reader (so that it
// can send what messaging::DetectClient refuses to). It sends --requests requests one after the
// other, inline frames stamped with its own numbers; every --malformed-every-th is malformed (a
// wrong colour encoding, a width that does not match the bytes, max_candidates 0, in turn). A
// reply is checked against what was asked: the client's guid and seq, the frame stamp echoed for
// a valid request, ERROR naming the fault for a malformed one. A reply that names another
// request's stamp, or comes for a seq the client did not send, is cross-talk. graspd is started
// by the bench (inline source, the shipped config and model) and must still run at the end.
//
// graspd's resident set is sampled once a second (/proc/PID/status VmRSS): its growth from the
// first sample past a tenth of the replies to the end is the soak figure (`--requests 700
// --clients 16`: over 10,000 requests; docs/reliability.md "Soak").
//
// Prints one line per client and the summary:
//   load-bench: clients=16 requests=96 ok=64 refused=32 crosstalk=0 lost=0 graspd=alive
//     valid_p50_ms=… valid_p99_ms=… malformed_p50_ms=… malformed_p99_ms=… throughput_per_s=…
// Exit 0 when nothing was lost or crossed and graspd lives, 1 otherwise.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <signal.h>
#include <sys/wait.h>

#include "common/process.h"
#include "common/temp_dir.h"
#include "cranepick_idl/DetectGrasps.h"
#include "idl/topics.h"
#include "messaging/dds.h"
#include "messaging/messages.h"
#include "service/frame_source.h"
#include "tests/build_paths.h"

namespace cranepick {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using Request = cranepick_srv_dds__DetectGrasps_Request_;
using Response = cranepick_srv_dds__DetectGrasps_Response_;

struct LoadOptions {
  int clients = 16;
  int requests = 6;
  int malformed_every = 3;
  std::uint32_t domain = 97;
  int threads = 2;
  std::uint64_t seed = 31;
  bool rss_log = false;  ///< print every RSS sample
};

/// What one client saw.
struct ClientResult {
  int ok = 0;         ///< valid requests answered with their own frame
  int refused = 0;    ///< malformed requests answered ERROR naming the fault
  int crosstalk = 0;  ///< replies that were not the answer to what was asked
  int lost = 0;       ///< requests without a reply within the timeout
  std::vector<double> valid_ms;
  std::vector<double> malformed_ms;
  std::string first_problem;
};

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double at = p / 100.0 * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(at);
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (at - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

/// Replies taken by every client so far (the RSS samples' x axis).
std::atomic<long> g_replies{0};

/// Client `index`: its requests in turn, each waited for (at most 120 s) before the next.
ClientResult RunClient(int index, const LoadOptions& options, const detection::RgbdFrame& frame) {
  ClientResult result;
  const dds::Participant participant(options.domain);
  const dds::Topic request_topic(participant, cranepick_srv_dds__DetectGrasps_Request__desc,
                                 idl::kDetectRequestTopic);
  const dds::Topic reply_topic(participant, cranepick_srv_dds__DetectGrasps_Response__desc,
                               idl::kDetectReplyTopic);
  const dds::Writer<Request> writer(participant, request_topic, dds::ReliableQos());
  const dds::Reader<Response> reader(participant, reply_topic, dds::ReliableQos(64));
  const auto problem = [&result](const std::string& what) {
    if (result.first_problem.empty()) result.first_problem = what;
  };
  if (!writer.WaitForReaders(1, 60s) || !reader.WaitForWriters(1, 60s)) {
    result.lost = options.requests;
    problem("graspd did not match within 60 s");
    return result;
  }
  const std::uint64_t guid = 0x10adbe0000000000ULL + static_cast<std::uint64_t>(index);
  // A request written before graspd's reader has matched this writer is lost (volatile topics):
  // the first request is repeated, with a new seq, until something answers it.
  std::int64_t seq = 0;
  for (int k = 0; k < options.requests; ++k) {
    const bool malformed = options.malformed_every > 0 && (k + 1) % options.malformed_every == 0;
    detection::RgbdFrame f = frame;
    f.stamp_s = 1.0e6 * (index + 1) + k;
    messaging::DetectRequest request;
    request.frame = f;
    const messaging::EncodedRequest encoded(request);
    Request sample = encoded.sample();
    std::string fault;
    // The faults in turn, over the malformed requests.
    switch (options.malformed_every > 0 ? (k / options.malformed_every) % 3 : 0) {
      case 0:
        fault = "colour_encoding 'rgb8'";
        if (malformed) sample.frame.colour_encoding = const_cast<char*>("rgb8");
        break;
      case 1:
        fault = "needs";  // "320x480 bgr8 needs … bytes"
        if (malformed) sample.frame.intrinsics.width = 320;
        break;
      default:
        fault = "max_candidates 0";
        if (malformed) sample.max_candidates = 0;
        break;
    }
    std::optional<messaging::DetectReply> reply;
    double ms = 0.0;
    for (int attempt = 0; attempt < (k == 0 ? 5 : 1) && !reply; ++attempt) {
      sample.guid = guid;
      sample.seq = ++seq;
      const auto sent = Clock::now();
      writer.Write(sample);
      const auto deadline = sent + (k == 0 ? 30s : 120s);
      while (!reply && Clock::now() < deadline) {
        reader.TakeEach([&](const Response& r, const dds_sample_info_t&) {
          if (r.guid != guid) return;  // another client's reply: every reader sees every reply
          if (r.seq != seq) {
            ++result.crosstalk;
            problem("a reply to seq " + std::to_string(r.seq) + " while seq " +
                    std::to_string(seq) + " was asked");
            return;
          }
          reply = messaging::DecodeReply(r);
        });
        if (!reply) std::this_thread::sleep_for(1ms);
      }
      ms = std::chrono::duration<double, std::milli>(Clock::now() - sent).count();
    }
    if (!reply) {
      ++result.lost;
      problem("no reply to seq " + std::to_string(seq));
      continue;
    }
    ++g_replies;
    if (malformed) {
      if (reply->status == messaging::DetectStatus::kError &&
          reply->message.find(fault) != std::string::npos) {
        ++result.refused;
        result.malformed_ms.push_back(ms);
      } else {
        ++result.crosstalk;
        problem("malformed seq " + std::to_string(seq) + " answered '" + reply->message + "'");
      }
    } else if (reply->status != messaging::DetectStatus::kError &&
               reply->frame_stamp_s == f.stamp_s) {
      ++result.ok;
      result.valid_ms.push_back(ms);
    } else {
      ++result.crosstalk;
      problem("valid seq " + std::to_string(seq) + " answered with stamp " +
              std::to_string(reply->frame_stamp_s) + " (asked " + std::to_string(f.stamp_s) +
              "): " + reply->message);
    }
  }
  return result;
}

int RunLoad(const LoadOptions& options) {
  const TempDir scratch("load-bench");
  const fs::path bin = build_tree::BinDir();
  const fs::path source = build_tree::SourceDir();
  const ChildOptions quiet{
      .environment = {}, .search_path = false, .pipes = false, .destroy_grace = 5000ms};
  {
    ChildProcess render(bin / "crane-sim",
                        {"render", "--out", (scratch.path() / "scene").string(), "--seed",
                         std::to_string(options.seed), "--min-logs", "5", "--max-logs", "9",
                         "--camera", (source / "deploy/config/camera.yaml").string(), "--sequencer",
                         (source / "deploy/config/sequencer.yaml").string()},
                        scratch.path() / "render.log", quiet);
    if (render.Wait(std::chrono::minutes(5)) != 0) {
      throw std::runtime_error("crane-sim render failed; see " +
                               (scratch.path() / "render.log").string());
    }
  }
  const fs::path scene = scratch.path() / "scene";
  const detection::RgbdFrame frame =
      service::ReadFramePair(scene / "rgb.png", scene / "depth.png", scene / "scene.json", {});

  const fs::path graspd_log = scratch.path() / "graspd.log";
  ChildProcess graspd(
      bin / "graspd",
      {"--config", (source / "deploy/config/graspd.yaml").string(), "--source", "inline",
       "--domain", std::to_string(options.domain), "--threads", std::to_string(options.threads)},
      graspd_log, quiet);
  const auto ready_deadline = Clock::now() + 120s;
  for (;;) {
    std::FILE* log = std::fopen(graspd_log.c_str(), "r");
    std::string text;
    if (log != nullptr) {
      char buffer[4096];
      for (std::size_t n = std::fread(buffer, 1, sizeof buffer, log); n > 0;
           n = std::fread(buffer, 1, sizeof buffer, log)) {
        text.append(buffer, n);
      }
      std::fclose(log);
    }
    if (text.find("ready:") != std::string::npos) break;
    if (!graspd.Running() || Clock::now() > ready_deadline) {
      throw std::runtime_error("graspd did not get ready:\n" + text);
    }
    std::this_thread::sleep_for(50ms);
  }

  std::vector<ClientResult> results(static_cast<std::size_t>(options.clients));
  const auto start = Clock::now();
  // graspd's RSS once a second while the clients run: (replies so far, kB).
  std::vector<std::pair<long, long>> rss;
  std::atomic<bool> clients_done{false};
  std::thread sampler([&] {
    while (!clients_done) {
      rss.emplace_back(g_replies.load(), ResidentKb(graspd.pid()).value_or(0));
      for (int i = 0; i < 20 && !clients_done; ++i) std::this_thread::sleep_for(50ms);
    }
    rss.emplace_back(g_replies.load(), ResidentKb(graspd.pid()).value_or(0));
  });
  {
    std::vector<std::thread> threads;
    threads.reserve(static_cast<std::size_t>(options.clients));
    for (int i = 0; i < options.clients; ++i) {
      threads.emplace_back([&, i] {
        try {
          results[static_cast<std::size_t>(i)] = RunClient(i, options, frame);
        } catch (const std::exception& e) {
          results[static_cast<std::size_t>(i)].lost = options.requests;
          results[static_cast<std::size_t>(i)].first_problem = e.what();
        }
      });
    }
    for (std::thread& t : threads) t.join();
  }
  clients_done = true;
  sampler.join();
  const double wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  const bool alive = graspd.Running();
  graspd.Signal(SIGTERM);
  graspd.Wait(60s);

  ClientResult total;
  for (std::size_t i = 0; i < results.size(); ++i) {
    const ClientResult& r = results[i];
    std::printf("client %zu: ok=%d refused=%d crosstalk=%d lost=%d%s%s\n", i, r.ok, r.refused,
                r.crosstalk, r.lost,
                r.first_problem.empty() ? "" : " first problem: ", r.first_problem.c_str());
    total.ok += r.ok;
    total.refused += r.refused;
    total.crosstalk += r.crosstalk;
    total.lost += r.lost;
    total.valid_ms.insert(total.valid_ms.end(), r.valid_ms.begin(), r.valid_ms.end());
    total.malformed_ms.insert(total.malformed_ms.end(), r.malformed_ms.begin(),
                              r.malformed_ms.end());
  }
  // Growth after warm-up: from the first sample past a tenth of the replies to the last.
  const long total_replies = rss.back().first;
  long warm_kb = rss.back().second;
  for (const auto& [replies, kb] : rss) {
    if (replies * 10 >= total_replies) {
      warm_kb = kb;
      break;
    }
  }
  long max_kb = 0;
  for (const auto& sample : rss) max_kb = std::max(max_kb, sample.second);
  if (options.rss_log) {
    for (const auto& [replies, kb] : rss)
      std::printf("rss: replies=%ld graspd_kb=%ld\n", replies, kb);
  }
  std::printf(
      "load-bench: graspd_rss_warm_kb=%ld graspd_rss_end_kb=%ld graspd_rss_growth_kb=%ld "
      "graspd_rss_max_kb=%ld samples=%zu\n",
      warm_kb, rss.back().second, rss.back().second - warm_kb, max_kb, rss.size());
  std::printf(
      "load-bench: clients=%d requests=%d ok=%d refused=%d crosstalk=%d lost=%d graspd=%s "
      "valid_p50_ms=%.1f valid_p99_ms=%.1f malformed_p50_ms=%.1f malformed_p99_ms=%.1f "
      "throughput_per_s=%.2f\n",
      options.clients, options.clients * options.requests, total.ok, total.refused, total.crosstalk,
      total.lost, alive ? "alive" : "dead", Percentile(total.valid_ms, 50),
      Percentile(total.valid_ms, 99), Percentile(total.malformed_ms, 50),
      Percentile(total.malformed_ms, 99), static_cast<double>(total.ok + total.refused) / wall_s);
  return total.crosstalk == 0 && total.lost == 0 && alive ? 0 : 1;
}

}  // namespace
}  // namespace cranepick

int main(int argc, char** argv) {
  CLI::App app{"load-bench: concurrent detect clients, valid and malformed, against one graspd"};
  cranepick::LoadOptions options;
  app.add_option("--clients", options.clients, "concurrent clients, each its own participant")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--requests", options.requests, "requests per client, one after the other")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--malformed-every", options.malformed_every,
                 "every Nth request is malformed (0: none)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--domain", options.domain, "DDS domain")
      ->check(CLI::Range(0, 232))
      ->capture_default_str();
  app.add_option("--threads", options.threads, "graspd's OpenCV threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--seed", options.seed, "crane-sim seed of the scene")->capture_default_str();
  app.add_flag("--rss-log", options.rss_log,
               "print graspd's RSS sample by sample (the soak's curve)");
  CLI11_PARSE(app, argc, argv);
  if (std::getenv("CYCLONEDDS_URI") == nullptr) {
    std::fprintf(stderr,
                 "load-bench: set CYCLONEDDS_URI (e.g. %s) "
                 "so that the bench's DDS traffic stays on loopback\n",
                 cranepick::build_tree::LoopbackDdsUri().c_str());
    return 2;
  }
  try {
    return cranepick::RunLoad(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "load-bench: %s\n", e.what());
    return 1;
  }
}
