// crane-view's web side against real sockets on 127.0.0.1: the page and its files, refusals of
// what it does not serve (bad paths, traversal, methods, oversized and slow requests, too many
// connections, oversized WebSocket messages), and the live picture; after every refusal it
// goes on serving.

#include "view/view_server.h"

#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/config.h"
#include "tests/test_support.h"
#include "tests/view/view_test_support.h"

namespace cranepick::view {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
using tcp = asio::ip::tcp;
using ::testing::HasSubstr;
using ::testing::StartsWith;
using namespace std::chrono_literals;

using testing::ShippedSettings;

class ViewServerTest : public ::testing::Test {
 protected:
  ViewServerOptions Options() {
    ViewServerOptions o;
    o.port = 0;
    o.request_timeout = 500ms;
    o.max_connections = 4;
    o.push_period = 20ms;
    return o;
  }

  /// Sends `request` on a fresh connection and returns everything the server sends until it
  /// closes (or 5 s pass).
  std::string Exchange(const std::string& request) {
    asio::io_context io;
    tcp::socket socket(io);
    socket.connect({asio::ip::make_address("127.0.0.1"), server_->port()});
    // The server may answer and close before all of an oversized request is written.
    boost::system::error_code ignored;
    asio::write(socket, asio::buffer(request), ignored);
    return ReadAll(socket);
  }

  static std::string ReadAll(tcp::socket& socket, std::chrono::milliseconds limit = 5000ms) {
    std::string out;
    const timeval tv{static_cast<time_t>(limit.count() / 1000),
                     static_cast<suseconds_t>(limit.count() % 1000 * 1000)};
    setsockopt(socket.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char buffer[4096];
    for (;;) {
      boost::system::error_code ec;
      const std::size_t n = socket.read_some(asio::buffer(buffer), ec);
      if (ec) break;  // closed, or the bound passed
      out.append(buffer, n);
    }
    return out;
  }

  std::string Get(const std::string& path) {
    return Exchange("GET " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  }

  void ExpectStillServing() {
    EXPECT_THAT(Get("/"), StartsWith("HTTP/1.1 200 OK")) << "it stopped serving";
  }

  ViewModel model_{ShippedSettings()};
  std::unique_ptr<ViewServer> server_ = std::make_unique<ViewServer>(Options(), model_);
};

TEST_F(ViewServerTest, ServesThePageItsFilesAndTheState) {
  const std::string page = Get("/");
  EXPECT_THAT(page, StartsWith("HTTP/1.1 200 OK"));
  EXPECT_THAT(page, HasSubstr("Content-Type: text/html"));
  EXPECT_THAT(page, HasSubstr("<script src=\"/app.js\">"));
  EXPECT_THAT(page, HasSubstr("Content-Security-Policy: default-src 'self'"));
  EXPECT_THAT(Get("/app.js"), HasSubstr("Content-Type: text/javascript"));
  EXPECT_THAT(Get("/style.css"), HasSubstr("Content-Type: text/css"));
  EXPECT_THAT(Get("/index.html?reload=1"), StartsWith("HTTP/1.1 200 OK"));
  const std::string state = Get("/state.json");
  ASSERT_THAT(state, StartsWith("HTTP/1.1 200 OK"));
  const nlohmann::json json = nlohmann::json::parse(state.substr(state.find("\r\n\r\n") + 4));
  EXPECT_EQ(json["type"], "state");
  EXPECT_DOUBLE_EQ(json["cell"]["safe_height"].get<double>(), 0.55);
  const std::string head = Exchange("HEAD / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_THAT(head, StartsWith("HTTP/1.1 200 OK"));
  EXPECT_EQ(head.substr(head.find("\r\n\r\n") + 4), "") << "HEAD with a body";
}

TEST_F(ViewServerTest, RefusesWhatItDoesNotServeAndGoesOn) {
  EXPECT_THAT(Get("/nothing-here"), StartsWith("HTTP/1.1 404"));
  // Traversal finds no file system behind the names: nothing is read from disk.
  EXPECT_THAT(Get("/../../../../etc/passwd"), StartsWith("HTTP/1.1 404"));
  EXPECT_THAT(Get("/%2e%2e/%2e%2e/etc/passwd"), StartsWith("HTTP/1.1 404"));
  EXPECT_THAT(Get("/app.js/../../../etc/shadow"), StartsWith("HTTP/1.1 404"));
  const std::string post = Exchange("POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 4\r\n\r\nmove");
  EXPECT_THAT(post, StartsWith("HTTP/1.1 405"));
  EXPECT_THAT(post, HasSubstr("Allow: GET, HEAD"));
  EXPECT_THAT(Exchange("PUT /ws HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n"),
              StartsWith("HTTP/1.1 405"));
  EXPECT_THAT(
      Exchange("GET / HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(20000, 'a') + "\r\n\r\n"),
      StartsWith("HTTP/1.1 431"));
  EXPECT_THAT(Exchange("POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n" +
                       std::string(100000, 'x')),
              StartsWith("HTTP/1.1 413"));
  EXPECT_THAT(Exchange("HELLO CRANE\r\n\r\n"), StartsWith("HTTP/1.1 400"));
  EXPECT_THAT(Exchange(std::string("GET /\x01\x02 HTTP/1.1\r\n\r\n")), StartsWith("HTTP/1.1 400"));
  // A WebSocket anywhere but /ws.
  EXPECT_THAT(Exchange("GET /state.json HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                       "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                       "Sec-WebSocket-Version: 13\r\n\r\n"),
              StartsWith("HTTP/1.1 404"));
  ExpectStillServing();
  EXPECT_GE(server_->stats().refused, 9u);
}

TEST_F(ViewServerTest, ASlowClientIsCutOffWhileOthersAreServed) {
  asio::io_context io;
  tcp::socket slow(io);
  slow.connect({asio::ip::make_address("127.0.0.1"), server_->port()});
  asio::write(slow, asio::buffer(std::string("GET / HTTP/1.1\r\nHost: x\r\n")));  // never ends
  ExpectStillServing();  // served while the slow one dawdles
  // The header never completes: the server closes after its request timeout (0.5 s here).
  const std::string got = ReadAll(slow, 10000ms);
  EXPECT_EQ(got, "") << "answered a request that never came whole";
  boost::system::error_code ec;
  char byte = 0;
  EXPECT_EQ(slow.read_some(asio::buffer(&byte, 1), ec), 0u);
  EXPECT_TRUE(ec == asio::error::eof || ec == asio::error::connection_reset) << ec.message();
  ExpectStillServing();
}

TEST_F(ViewServerTest, TooManyConnectionsGet503) {
  asio::io_context io;
  std::vector<tcp::socket> idle;
  for (int i = 0; i < 4; ++i) {
    idle.emplace_back(io);
    idle.back().connect({asio::ip::make_address("127.0.0.1"), server_->port()});
  }
  ASSERT_TRUE(
      cranepick::testing::WaitFor([&] { return server_->stats().open_connections == 4; }, 5s));
  EXPECT_THAT(Get("/"), StartsWith("HTTP/1.1 503"));
  idle.clear();
  ASSERT_TRUE(
      cranepick::testing::WaitFor([&] { return server_->stats().open_connections == 0; }, 5s));
  ExpectStillServing();
}

/// A WebSocket client of the test: the page's side of /ws. Every operation is asynchronous under
/// the stream's 5 s expiry (a synchronous Beast call would ignore it and could wait for ever).
class LiveClient {
 public:
  explicit LiveClient(unsigned short port) : ws_(io_) {
    beast::error_code ec = asio::error::timed_out;
    beast::get_lowest_layer(ws_).expires_after(5s);
    beast::get_lowest_layer(ws_).async_connect({asio::ip::make_address("127.0.0.1"), port},
                                               [&](beast::error_code e) { ec = e; });
    Run();
    if (!ec) {
      ec = asio::error::timed_out;
      beast::get_lowest_layer(ws_).expires_after(5s);
      ws_.async_handshake("127.0.0.1", "/ws", [&](beast::error_code e) { ec = e; });
      Run();
    }
    if (ec)
      throw std::runtime_error("no WebSocket at 127.0.0.1:" + std::to_string(port) +
                               "/ws: " + ec.message());
  }
  /// The next message's JSON (null when none came within 5 s, or the socket closed).
  nlohmann::json Next() {
    beast::flat_buffer buffer;
    beast::error_code ec = asio::error::timed_out;
    beast::get_lowest_layer(ws_).expires_after(5s);
    ws_.async_read(buffer, [&](beast::error_code e, std::size_t) { ec = e; });
    Run();
    if (ec) return nullptr;
    return nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  }
  /// Sends `text` as one message; the error, if it could not (within 5 s).
  beast::error_code Send(const std::string& text) {
    beast::error_code ec = asio::error::timed_out;
    beast::get_lowest_layer(ws_).expires_after(5s);
    ws_.async_write(asio::buffer(text), [&](beast::error_code e, std::size_t) { ec = e; });
    Run();
    return ec;
  }

 private:
  void Run() {
    io_.restart();
    io_.run();  // until the operation ends: done, failed, or the expiry closed the socket
  }

  asio::io_context io_;
  beast::websocket::stream<beast::tcp_stream> ws_;
};

TEST_F(ViewServerTest, TheLivePictureFollowsTheModel) {
  LiveClient client(server_->port());
  nlohmann::json first = client.Next();
  ASSERT_FALSE(first.is_null());
  EXPECT_EQ(first["type"], "state");
  EXPECT_TRUE(first["detection"].is_null());

  messaging::DetectReply reply;
  reply.seq = 41;
  reply.status = messaging::DetectStatus::kOk;
  reply.candidates.resize(5);
  model_.OnReply(reply);
  nlohmann::json next = client.Next();
  ASSERT_FALSE(next.is_null());
  EXPECT_EQ(next["detection"]["seq"], 41);
  EXPECT_EQ(next["detection"]["candidates"].size(), 5u);

  camera::RgbdFrame frame;
  frame.bgr = cv::Mat(24, 32, CV_8UC3, cv::Scalar(1, 2, 3));
  frame.depth = cv::Mat(24, 32, CV_32F, cv::Scalar(1.0f));
  frame.stamp_s = 3.0;
  model_.OnFrame(frame, WallClockS());
  bool saw_frame = false;
  for (int i = 0; i < 3 && !saw_frame; ++i) {
    const nlohmann::json m = client.Next();
    ASSERT_FALSE(m.is_null());
    saw_frame = m["type"] == "frame" && m["stamp_s"] == 3.0;
  }
  EXPECT_TRUE(saw_frame);

  // A second tab gets the same picture.
  LiveClient second(server_->port());
  bool second_saw_reply = false;
  for (int i = 0; i < 3 && !second_saw_reply; ++i) {
    const nlohmann::json m = second.Next();
    ASSERT_FALSE(m.is_null());
    second_saw_reply = m["type"] == "state" && m["detection"]["seq"] == 41;
  }
  EXPECT_TRUE(second_saw_reply);
  EXPECT_EQ(server_->stats().websockets, 2u);
}

// Frames, replies and the sequencer's choice are what the operator watches: they go the moment
// they come, not at the next push period; the crane's state and graspd's status wait for it.
TEST_F(ViewServerTest, NewsGoesAtOnceTheRestOncePerPeriod) {
  server_.reset();  // one server per model: it holds the model's change hook
  ViewServerOptions options = Options();
  options.push_period = 60s;  // far beyond the 5 s a client here waits for a message
  server_ = std::make_unique<ViewServer>(options, model_);
  LiveClient client(server_->port());
  ASSERT_FALSE(client.Next().is_null()) << "no state on connecting";

  CraneStateView crane;
  crane.stamp_s = 7.0;
  model_.OnCraneState(crane);  // waits for the period
  messaging::DetectReply reply;
  reply.seq = 42;
  reply.status = messaging::DetectStatus::kOk;
  model_.OnReply(reply);  // goes at once, with the crane's change
  const nlohmann::json state = client.Next();
  ASSERT_FALSE(state.is_null()) << "the reply did not go at once";
  EXPECT_EQ(state["detection"]["seq"], 42);
  EXPECT_DOUBLE_EQ(state["crane"]["stamp_s"].get<double>(), 7.0);

  camera::RgbdFrame frame;
  frame.bgr = cv::Mat(24, 32, CV_8UC3, cv::Scalar(1, 2, 3));
  frame.stamp_s = 8.0;
  model_.OnFrame(frame, WallClockS());
  const nlohmann::json next = client.Next();
  ASSERT_FALSE(next.is_null()) << "the frame did not go at once";
  EXPECT_EQ(next["type"], "frame");
  EXPECT_DOUBLE_EQ(next["stamp_s"].get<double>(), 8.0);
}

TEST_F(ViewServerTest, AWebSocketClientThatSendsTooMuchIsClosed) {
  LiveClient client(server_->port());
  ASSERT_FALSE(client.Next().is_null());
  client.Send(std::string(std::size_t{64} * 1024, 'x'));  // refused or cut: either is right
  // The server closes: reads end with an error (a close or a reset), not with more pictures.
  bool closed = false;
  for (int i = 0; i < 50 && !closed; ++i) closed = client.Next().is_null();
  EXPECT_TRUE(closed);
  ExpectStillServing();
}

}  // namespace
}  // namespace cranepick::view
