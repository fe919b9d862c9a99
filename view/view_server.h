#pragma once

/// @file
/// crane-view's web side (Boost.Beast): the page and its script over HTTP, the live picture over
/// a WebSocket. Read-only: it serves what the ViewModel holds and takes nothing from a browser
/// but GET requests and WebSocket closes. Bad requests get a status and the connection closes;
/// the server goes on serving (docs/view.md lists the limits).

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "view/view_model.h"

namespace cranepick::view {

struct ViewServerOptions {
  std::string address = "127.0.0.1";
  unsigned short port = 8088;  ///< 0: any free port (tests); port() tells which
  /// A request's header must arrive whole within this, or the connection closes (slow clients).
  std::chrono::milliseconds request_timeout{10000};
  std::size_t max_header_bytes = 8192;
  int max_connections = 32;  ///< beyond: 503 and close
  /// A new frame, detection reply or choice goes to each page at once; other state changes at
  /// most once per client this often.
  std::chrono::milliseconds push_period{100};
};

/// Counters, for the tests and the daemon's log.
struct ViewServerStats {
  std::uint64_t requests = 0;    ///< HTTP requests answered (any status)
  std::uint64_t refused = 0;     ///< answered 4xx/5xx, or closed for a timeout or a bad request
  std::uint64_t websockets = 0;  ///< WebSocket clients accepted
  std::uint64_t messages = 0;    ///< WebSocket messages sent
  std::uint64_t dropped = 0;     ///< frames a slow WebSocket client skipped
  int open_connections = 0;
};

class ViewServer {
 public:
  /// Binds and starts serving on a thread of its own, and takes the model's change hook
  /// (ViewModel::SetOnChange) until it ends: the pages are pushed what changed when it changes.
  /// Throws std::runtime_error naming the address and port when it cannot listen there.
  ViewServer(ViewServerOptions options, ViewModel& model);
  ~ViewServer();
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;

  unsigned short port() const;
  ViewServerStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The page's files, built into the binary: path ("/", "/app.js", …) → content type and body;
/// nullptr for any other path (nothing is ever read from disk).
struct Asset {
  const char* content_type;
  const std::string* body;
};
const Asset* FindAsset(const std::string& path);

}  // namespace cranepick::view
