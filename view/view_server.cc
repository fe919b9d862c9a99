#include "view/view_server.h"

#include <array>
#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace cranepick::view {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

class LiveSession;

/// What every session shares: the model, the limits, the counters, the live sessions. Touched
/// only from the server's one io thread, but read by stats() from others: the counters are
/// atomic.
struct Shared {
  const ViewModel& model;
  ViewServerOptions options;
  std::vector<std::weak_ptr<LiveSession>> live{};  ///< woken when the model changes
  std::atomic<std::uint64_t> requests{0};
  std::atomic<std::uint64_t> refused{0};
  std::atomic<std::uint64_t> websockets{0};
  std::atomic<std::uint64_t> messages{0};
  std::atomic<std::uint64_t> dropped{0};
  std::atomic<int> open{0};
};

/// Counts a connection while it lives.
class Open {
 public:
  explicit Open(Shared& shared) : shared_(shared) { ++shared_.open; }
  ~Open() { --shared_.open; }
  Open(const Open&) = delete;
  Open& operator=(const Open&) = delete;

 private:
  Shared& shared_;
};

/// One browser's live picture, pushed when the model changes (Wake): a new frame, a new
/// detection reply or the sequencer's choice go at once; other state changes (the crane moving,
/// graspd's status) at most once a push period. Never more than one write in flight: a slow
/// reader skips updates instead of queueing them.
class LiveSession : public std::enable_shared_from_this<LiveSession> {
 public:
  LiveSession(tcp::socket socket, Shared& shared)
      : ws_(std::move(socket)), timer_(ws_.get_executor()), shared_(shared), open_(shared) {}

  void Start(const http::request<http::string_body>& request) {
    websocket::stream_base::timeout timeouts =
        websocket::stream_base::timeout::suggested(beast::role_type::server);
    timeouts.idle_timeout = std::chrono::seconds(30);  // a browser that vanished is dropped
    timeouts.keep_alive_pings = true;
    ws_.set_option(timeouts);
    ws_.read_message_max(4096);  // a page says nothing; anything large is not a page
    ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& response) {
      response.set(http::field::server, "crane-view");
    }));
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
      if (ec) {
        ++self->shared_.refused;
        return;
      }
      ++self->shared_.websockets;
      self->shared_.live.push_back(self);
      self->Read();
      self->Push();
    });
  }

  /// The model changed (on the io thread).
  void Wake() {
    if (closed_) return;
    Push();
  }

 private:
  void Read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        // Closed by the browser, timed out, or sent something we do not take: done.
        self->closed_ = true;
        self->timer_.cancel();
        return;
      }
      self->buffer_.consume(self->buffer_.size());  // read-only: what it says is dropped
      self->Read();
    });
  }

  /// Sends what is due: the newest frame if it is new, else the state if something urgent
  /// changed or a push period has passed since the last state went (else a timer sends it then).
  void Push() {
    if (closed_ || writing_) return;  // a write in flight pushes again when it is done
    const std::uint64_t frame_version = shared_.model.frame_version();
    const std::uint64_t version = shared_.model.version();
    const std::uint64_t urgent = shared_.model.urgent_version();
    if (frame_version != sent_frame_version_) {
      if (std::shared_ptr<const std::string> frame = shared_.model.FrameJson()) {
        if (sent_frame_version_ != 0) shared_.dropped += frame_version - sent_frame_version_ - 1;
        sent_frame_version_ = frame_version;
        return Write(frame);
      }
    }
    if (version == sent_version_) return;
    const auto now = std::chrono::steady_clock::now();
    if (urgent == sent_urgent_ && now < last_state_ + shared_.options.push_period) {
      if (!timer_armed_) {
        timer_armed_ = true;
        timer_.expires_at(last_state_ + shared_.options.push_period);
        timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
          self->timer_armed_ = false;
          if (!ec) self->Push();
        });
      }
      return;
    }
    sent_version_ = version;
    sent_urgent_ = urgent;
    last_state_ = now;
    Write(shared_.model.StateJson());
  }

  void Write(const std::shared_ptr<const std::string>& message) {
    writing_ = true;
    ws_.text(true);
    ws_.async_write(asio::buffer(*message),
                    [self = shared_from_this(), message](beast::error_code ec, std::size_t) {
                      self->writing_ = false;
                      if (ec) {
                        self->closed_ = true;
                        self->timer_.cancel();
                        return;
                      }
                      ++self->shared_.messages;
                      // What changed while this was on its way (the state that belongs with a
                      // frame, a newer frame) goes now.
                      self->Push();
                    });
  }

  websocket::stream<beast::tcp_stream> ws_;
  asio::steady_timer timer_;
  beast::flat_buffer buffer_;
  Shared& shared_;
  Open open_;
  bool writing_ = false;
  bool closed_ = false;
  bool timer_armed_ = false;
  std::uint64_t sent_version_ = ~std::uint64_t{0};
  std::uint64_t sent_frame_version_ = 0;
  std::uint64_t sent_urgent_ = ~std::uint64_t{0};
  std::chrono::steady_clock::time_point last_state_{};
};

/// One HTTP connection: requests in turn, each answered, until the browser closes, a request is
/// bad, or it upgrades to the live picture.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, Shared& shared)
      : stream_(std::move(socket)), shared_(shared), open_(shared) {}

  void Start() { Read(); }

  /// Over the connection limit: a 503 and close.
  void Refuse() { Reply(http::status::service_unavailable, "too many connections"); }

 private:
  void Read() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(shared_.options.max_header_bytes));
    parser_->body_limit(1024);  // a GET has no body; nothing else is served
    stream_.expires_after(shared_.options.request_timeout);
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->OnRead(ec); });
  }

  void OnRead(beast::error_code ec) {
    if (ec == http::error::end_of_stream) return Close();
    if (ec == beast::error::timeout) {
      ++shared_.refused;  // a request that never came whole: the socket is closed already
      return;
    }
    if (ec == http::error::header_limit) {
      return Reply(http::status::request_header_fields_too_large, "request header too large");
    }
    if (ec == http::error::body_limit) {
      return Reply(http::status::payload_too_large, "request body too large");
    }
    if (ec) return Reply(http::status::bad_request, "bad request: " + ec.message());

    http::request<http::string_body> request = parser_->release();
    const std::string target(request.target());
    const std::string path = target.substr(0, target.find('?'));
    if (websocket::is_upgrade(request)) {
      if (path != "/ws") return Reply(http::status::not_found, "no WebSocket at " + path);
      ++shared_.requests;
      stream_.expires_never();
      std::make_shared<LiveSession>(stream_.release_socket(), shared_)->Start(request);
      return;
    }
    if (request.method() != http::verb::get && request.method() != http::verb::head) {
      return Reply(http::status::method_not_allowed, "read-only: GET only", "GET, HEAD");
    }
    if (path == "/state.json") {
      return Send(http::status::ok, "application/json", *shared_.model.StateJson(),
                  request.keep_alive(), request.method() == http::verb::head);
    }
    if (const Asset* asset = FindAsset(path)) {
      return Send(http::status::ok, asset->content_type, *asset->body, request.keep_alive(),
                  request.method() == http::verb::head);
    }
    // Never a file system path: "/../etc/passwd" and the like are just names not served.
    return Reply(http::status::not_found, "not found");
  }

  static void Fill(http::response<http::string_body>& response, const char* type, std::string body,
                   bool keep_alive) {
    response.set(http::field::server, "crane-view");
    response.set(http::field::content_type, type);
    response.set(http::field::cache_control, "no-store");
    response.set("X-Content-Type-Options", "nosniff");
    response.set("Content-Security-Policy",
                 "default-src 'self'; img-src 'self' data:; connect-src 'self'");
    response.keep_alive(keep_alive);
    response.body() = std::move(body);
    response.prepare_payload();
  }

  /// An error status: a line of text, and the connection closes.
  void Reply(http::status status, const std::string& why, const char* allow = nullptr) {
    ++shared_.refused;
    ++shared_.requests;
    auto response = std::make_shared<http::response<http::string_body>>(status, 11);
    if (allow != nullptr) response->set(http::field::allow, allow);
    Fill(*response, "text/plain", "crane-view: " + why + "\n", false);
    stream_.expires_after(std::chrono::seconds(5));
    http::async_write(
        stream_, *response,
        [self = shared_from_this(), response](beast::error_code, std::size_t) { self->Close(); });
  }

  void Send(http::status status, const char* type, const std::string& body, bool keep_alive,
            bool head) {
    ++shared_.requests;
    auto response = std::make_shared<http::response<http::string_body>>(status, 11);
    Fill(*response, type, head ? std::string() : body, keep_alive);
    if (head) response->content_length(body.size());
    stream_.expires_after(shared_.options.request_timeout);
    http::async_write(
        stream_, *response,
        [self = shared_from_this(), response, keep_alive](beast::error_code ec, std::size_t) {
          if (ec || !keep_alive) return self->Close();
          self->Read();
        });
  }

  /// A lingering close: our side ends, and what the client still sends is read and dropped for
  /// up to a second, so that closing with unread bytes (an oversized request) does not reset the
  /// connection before the client has read our answer.
  void Close() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.expires_after(std::chrono::seconds(1));
    Drain();
  }

  void Drain() {
    stream_.async_read_some(asio::buffer(drain_),
                            [self = shared_from_this()](beast::error_code ec, std::size_t) {
                              if (!ec) self->Drain();
                            });
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::array<char, 4096> drain_{};
  Shared& shared_;
  Open open_;
};

}  // namespace

struct ViewServer::Impl {
  Impl(ViewServerOptions options, ViewModel& view_model)
      : model(view_model), shared{view_model, std::move(options)}, acceptor(io) {
    beast::error_code ec;
    const asio::ip::address address = asio::ip::make_address(shared.options.address, ec);
    if (ec) {
      throw std::runtime_error("crane-view: listen address '" + shared.options.address +
                               "' is not an IP address");
    }
    const tcp::endpoint endpoint(address, shared.options.port);
    const auto fail = [&](const char* what) {
      throw std::runtime_error("crane-view: cannot listen on " + shared.options.address + ":" +
                               std::to_string(shared.options.port) + ": " + what + ": " +
                               ec.message());
    };
    acceptor.open(endpoint.protocol(), ec);
    if (ec) fail("open");
    acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    acceptor.bind(endpoint, ec);
    if (ec) fail("bind");
    acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) fail("listen");
    port = acceptor.local_endpoint().port();
    Accept();
    // From the feed's thread, with the model locked: one wake-up posted for a burst of changes.
    model.SetOnChange([this] {
      if (!wake_posted.exchange(true)) asio::post(io, [this] { WakeSessions(); });
    });
    thread = std::thread([this] { io.run(); });
  }

  ~Impl() {
    model.SetOnChange(nullptr);
    io.stop();
    thread.join();
  }

  void WakeSessions() {
    wake_posted = false;
    std::vector<std::weak_ptr<LiveSession>>& live = shared.live;
    std::erase_if(live, [](const std::weak_ptr<LiveSession>& s) { return s.expired(); });
    for (const std::weak_ptr<LiveSession>& weak : live) {
      if (const std::shared_ptr<LiveSession> session = weak.lock()) session->Wake();
    }
  }

  void Accept() {
    acceptor.async_accept(io, [this](beast::error_code ec, tcp::socket socket) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) {
        const bool full = shared.open.load() >= shared.options.max_connections;
        auto session = std::make_shared<HttpSession>(std::move(socket), shared);
        if (full) {
          session->Refuse();
        } else {
          session->Start();
        }
      }
      Accept();
    });
  }

  ViewModel& model;
  // Declared before the io context: sessions that die with its pending handlers still count
  // themselves out of `shared`.
  Shared shared;
  std::atomic<bool> wake_posted{false};
  asio::io_context io{1};
  tcp::acceptor acceptor;
  unsigned short port = 0;
  std::thread thread;
};

ViewServer::ViewServer(ViewServerOptions options, ViewModel& model)
    : impl_(std::make_unique<Impl>(std::move(options), model)) {}

ViewServer::~ViewServer() = default;

unsigned short ViewServer::port() const { return impl_->port; }

ViewServerStats ViewServer::stats() const {
  ViewServerStats stats;
  stats.requests = impl_->shared.requests.load();
  stats.refused = impl_->shared.refused.load();
  stats.websockets = impl_->shared.websockets.load();
  stats.messages = impl_->shared.messages.load();
  stats.dropped = impl_->shared.dropped.load();
  stats.open_connections = impl_->shared.open.load();
  return stats;
}

}  // namespace cranepick::view
