#include "plc/emulator/emulator_server.h"

// Boost 1.74's asio uses std::exchange without including <utility>.
#include <array>
#include <chrono>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>

namespace cranepick::plc {

namespace asio = boost::asio;
using asio::ip::tcp;

namespace {

/// What the server keeps of a session, whatever its stream: a way to close it.
class SessionBase {
 public:
  virtual ~SessionBase() = default;
  virtual void Close() = 0;
};

/// One client connection: read, split into ADUs, serve each, write the answers, read again.
/// `Stream` is a tcp::socket, or an ssl::stream over one whose handshake has completed.
template <typename Stream>
class Session final : public SessionBase, public std::enable_shared_from_this<Session<Stream>> {
 public:
  Session(Stream stream, PlcCore& core, int id, std::atomic<int>& connections)
      : socket_(std::move(stream)), core_(core), id_(id), connections_(connections) {
    ++connections_;
  }
  ~Session() override {
    core_.Disconnected(id_);
    --connections_;
  }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  void Start() {
    boost::system::error_code ignored;
    socket_.lowest_layer().set_option(tcp::no_delay(true), ignored);
    Read();
  }
  void Close() override {
    boost::system::error_code ignored;
    socket_.lowest_layer().close(ignored);
  }

 private:
  void Read() {
    socket_.async_read_some(asio::buffer(input_),
                            [self = this->shared_from_this()](
                                const boost::system::error_code& error, std::size_t size) {
                              if (error) return;  // closed or reset: the session ends
                              self->Serve(size);
                            });
  }

  void Serve(std::size_t size) {
    splitter_.Append(std::span<const std::uint8_t>(input_.data(), size));
    output_.clear();
    while (auto next = splitter_.Next()) {
      if (std::holds_alternative<modbus::FramingError>(*next)) {
        Close();  // not a Modbus/TCP stream: nothing sensible to answer
        return;
      }
      const auto& adu = std::get<std::vector<std::uint8_t>>(*next);
      modbus::DecodedRequest decoded = modbus::DecodeRequest(adu);
      if (const auto* request = std::get_if<modbus::Request>(&decoded)) {
        modbus::EncodeResponse(request->header, core_.Handle(id_, request->pdu), output_);
      } else if (const auto* reject = std::get_if<modbus::ExceptionReply>(&decoded)) {
        modbus::EncodeResponse(reject->header, reject->exception, output_);
      } else {
        Close();
        return;
      }
    }
    if (output_.empty()) {
      Read();
      return;
    }
    asio::async_write(socket_, asio::buffer(output_),
                      [self = this->shared_from_this()](const boost::system::error_code& error,
                                                        std::size_t /*size*/) {
                        if (!error) self->Read();
                      });
  }

  Stream socket_;
  PlcCore& core_;
  const int id_;
  std::atomic<int>& connections_;
  std::array<std::uint8_t, 1024> input_{};
  modbus::FrameSplitter splitter_;
  std::vector<std::uint8_t> output_;
};

}  // namespace

using TlsStream = asio::ssl::stream<tcp::socket>;

// How long a TLS client may take for its handshake before the connection is dropped (a
// plaintext client, or one that stalls, must not hold a session).
constexpr std::chrono::seconds kHandshakeTimeout{5};

struct EmulatorServer::Impl {
  Impl(PlcCore& plc, const std::string& address, std::uint16_t requested_port,
       const TlsSettings& tls_settings)
      : core(plc) {
    if (tls_settings.enabled()) tls.emplace(MakeTlsContext(tls_settings, TlsSide::kServer));
    boost::system::error_code error;
    const auto ip = asio::ip::make_address(address, error);
    if (error) throw std::runtime_error("plc-emulator: bad listen address '" + address + "'");
    const tcp::endpoint endpoint(ip, requested_port);
    acceptor.open(endpoint.protocol());
    acceptor.set_option(tcp::acceptor::reuse_address(true));
    acceptor.bind(endpoint, error);
    if (error) {
      throw std::runtime_error("plc-emulator: cannot listen on " + address + ":" +
                               std::to_string(requested_port) + ": " + error.message());
    }
    acceptor.listen();
    port = acceptor.local_endpoint().port();
  }

  void Accept(std::atomic<int>& connections) {
    acceptor.async_accept(
        [this, &connections](const boost::system::error_code& error, tcp::socket socket) {
          if (error) return;  // acceptor closed
          if (tls) {
            Handshake(std::move(socket), connections);
          } else {
            Serve(std::make_shared<Session<tcp::socket>>(std::move(socket), core, next_id++,
                                                         connections));
          }
          Accept(connections);
        });
  }

  template <typename S>
  void Serve(const std::shared_ptr<S>& session) {
    std::erase_if(sessions, [](const auto& weak) { return weak.expired(); });
    sessions.push_back(session);
    session->Start();
  }

  // Modbus/TCP Security: the session starts only after a handshake that verified the client's
  // certificate; anything else is counted, told to the log, and closed.
  void Handshake(tcp::socket socket, std::atomic<int>& connections) {
    auto stream = std::make_shared<TlsStream>(std::move(socket), *tls);
    auto timer = std::make_shared<asio::steady_timer>(io, kHandshakeTimeout);
    timer->async_wait([stream](const boost::system::error_code& e) {
      boost::system::error_code ignored;
      if (!e) stream->lowest_layer().close(ignored);
    });
    pending_handshakes.push_back(stream);
    stream->async_handshake(
        asio::ssl::stream_base::server,
        [this, stream, timer, &connections](const boost::system::error_code& e) {
          timer->cancel();
          std::erase_if(pending_handshakes, [&](const auto& p) { return p == stream; });
          if (e) {
            ++refused;
            if (log) log("refused a TLS client: " + e.message());
            boost::system::error_code ignored;
            stream->lowest_layer().close(ignored);
            return;
          }
          if (log) log("TLS client " + PeerSubject(stream->native_handle()));
          Serve(std::make_shared<Session<TlsStream>>(std::move(*stream), core, next_id++,
                                                     connections));
        });
  }

  PlcCore& core;
  std::optional<asio::ssl::context> tls;
  std::function<void(const std::string&)> log;
  std::atomic<int> refused{0};
  // One thread runs all socket and timer operations: the reactor needs no locking.
  asio::io_context io{BOOST_ASIO_CONCURRENCY_HINT_UNSAFE_IO};
  tcp::acceptor acceptor{io};
  std::vector<std::weak_ptr<SessionBase>> sessions;
  std::vector<std::shared_ptr<TlsStream>> pending_handshakes;
  int next_id = 1;
  std::uint16_t port = 0;
  std::thread thread;
};

EmulatorServer::EmulatorServer(PlcCore& core, const std::string& address, std::uint16_t port,
                               const TlsSettings& tls)
    : impl_(std::make_unique<Impl>(core, address, port, tls)) {}

EmulatorServer::~EmulatorServer() { Stop(); }

void EmulatorServer::Start() {
  impl_->Accept(connections_);
  impl_->thread = std::thread([this] { impl_->io.run(); });
}

void EmulatorServer::Stop() {
  if (!impl_->thread.joinable()) return;
  asio::post(impl_->io, [this] {
    boost::system::error_code ignored;
    impl_->acceptor.close(ignored);
    for (auto& weak : impl_->sessions) {
      if (auto session = weak.lock()) session->Close();
    }
    for (auto& stream : impl_->pending_handshakes) stream->lowest_layer().close(ignored);
  });
  impl_->thread.join();
}

std::uint16_t EmulatorServer::port() const { return impl_->port; }

bool EmulatorServer::tls() const { return impl_->tls.has_value(); }

int EmulatorServer::refused_handshakes() const { return impl_->refused.load(); }

void EmulatorServer::SetLog(std::function<void(const std::string&)> log) {
  impl_->log = std::move(log);
}

ScanRunner::ScanRunner(PlcCore& core, double speed) : core_(core), speed_(speed) {
  if (!(speed > 0.0)) throw std::invalid_argument("scan runner speed must be positive");
}

ScanRunner::~ScanRunner() { Stop(); }

void ScanRunner::Start() {
  running_ = true;
  thread_ = std::thread([this] {
    using Clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration_cast<Clock::duration>(
        std::chrono::duration<double>(core_.config().scan_period / speed_));
    auto next = Clock::now();
    while (running_) {
      core_.Step();
      ++scans_;
      next += period;
      const auto now = Clock::now();
      if (now > next + period) {
        ++overruns_;
        next = now;  // late: do not try to catch up with a burst of scans
      }
      std::this_thread::sleep_until(next);
    }
  });
}

void ScanRunner::Stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

}  // namespace cranepick::plc
