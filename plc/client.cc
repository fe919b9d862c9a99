#include "plc/client.h"

// Boost 1.74's asio uses std::exchange without including <utility>.
#include <array>
#include <cmath>
#include <future>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>

#include "plc/modbus.h"

namespace cranepick::plc {

namespace asio = boost::asio;
using asio::ip::tcp;

namespace {

// Cycles the reset bit stays set after Activate(), so that the PLC sees its rising edge even if
// one transaction is lost.
constexpr int kResetPulseCycles = 3;

std::string DescribeFaults(const Feedback& f) {
  std::string reason;
  const auto add = [&reason](const std::string& text) {
    reason += (reason.empty() ? "" : ", ") + text;
  };
  if ((f.status & status::kWatchdogTripped) != 0) add("PLC watchdog tripped");
  if ((f.status & status::kLimitFault) != 0) {
    add("limit fault on " +
        (f.fault_axis < kNumAxes ? std::string(AxisName(f.fault_axis)) : std::string("an axis")));
  }
  if ((f.status & status::kEmergencyStop) != 0) add("emergency stop");
  return reason;
}

}  // namespace

std::string_view LinkStateName(LinkState state) {
  switch (state) {
    case LinkState::kUnconfigured:
      return "unconfigured";
    case LinkState::kInactive:
      return "inactive";
    case LinkState::kActive:
      return "active";
    case LinkState::kLinkLost:
      return "link_lost";
  }
  return "unknown";
}

struct Client::Impl {
  explicit Impl(ClientOptions o) : options(std::move(o)) {
    if (!(options.rate_hz >= 1.0 && options.rate_hz <= 1000.0)) {
      throw std::invalid_argument("PLC client rate " + std::to_string(options.rate_hz) +
                                  " Hz is outside 1..1000 Hz");
    }
    period = std::chrono::duration_cast<SteadyClock::duration>(
        std::chrono::duration<double>(1.0 / options.rate_hz));
    transaction_timeout =
        options.transaction_timeout.count() > 0
            ? std::chrono::duration_cast<SteadyClock::duration>(options.transaction_timeout)
            : std::max<SteadyClock::duration>(period, std::chrono::milliseconds(5));
    backoff = options.reconnect_min;
    if (options.tls.enabled()) tls_context.emplace(MakeTlsContext(options.tls, TlsSide::kClient));
    request.reserve(modbus::kMaxAduSize);
    response.resize(modbus::kMaxAduSize);
  }

  // ---- io thread only --------------------------------------------------------------------

  void Connect() {
    const std::uint64_t e0 = epoch;
    boost::system::error_code error;
    socket.close(error);
    const auto address = asio::ip::make_address(options.host, error);
    if (error) {
      Fail("bad PLC address '" + options.host + "'");
      return;
    }
    deadline.expires_after(options.connect_timeout);
    deadline.async_wait([this, e0](const boost::system::error_code& e) {
      if (!e && e0 == epoch) socket.close();  // the pending connect completes with an error
    });
    tls.reset();
    socket.async_connect(tcp::endpoint(address, options.port),
                         [this, e0](const boost::system::error_code& e) {
                           if (e0 != epoch) return;
                           if (e) {
                             deadline.cancel();
                             LinkLost("cannot connect to " + options.host + ":" +
                                      std::to_string(options.port) + ": " + e.message());
                             return;
                           }
                           boost::system::error_code ignored;
                           socket.set_option(tcp::no_delay(true), ignored);
                           if (tls_context) {
                             Handshake();
                             return;
                           }
                           deadline.cancel();
                           Connected();
                         });
  }

  /// Modbus/TCP Security: the TLS handshake, within what is left of the connect deadline.
  void Handshake() {
    tls = std::make_unique<asio::ssl::stream<tcp::socket&>>(socket, *tls_context);
    tls->async_handshake(asio::ssl::stream_base::client,
                         [this, e0 = epoch](const boost::system::error_code& e) {
                           if (e0 != epoch) return;
                           deadline.cancel();
                           if (e) {
                             LinkLost("TLS handshake with " + options.host + ":" +
                                      std::to_string(options.port) + " failed: " + e.message());
                             return;
                           }
                           Connected();
                         });
  }

  void Connected() {
    connected = true;
    backoff = options.reconnect_min;
    first_read_done = false;
    if (ever_connected) {
      const std::lock_guard lock(mutex);
      ++stats.reconnects;
    }
    ever_connected = true;
    next_tick = SteadyClock::now();
    Transaction();  // reads the position before anything is commanded
    ScheduleTick();
  }

  void ScheduleTick() {
    next_tick += period;
    const auto now = SteadyClock::now();
    if (next_tick + period < now) {
      // Fell more than a cycle behind (a stall): skip the lost ticks instead of bursting.
      const auto lost = (now - next_tick) / period;
      AddMissed(static_cast<std::uint64_t>(lost));
      next_tick += lost * period;
    }
    cycle_timer.expires_at(next_tick);
    cycle_timer.async_wait([this, e0 = epoch](const boost::system::error_code& e) {
      if (e || e0 != epoch || !connected) return;
      if (in_flight) {
        AddMissed(1);
      } else {
        Transaction();
      }
      ScheduleTick();
    });
  }

  void AddMissed(std::uint64_t n) {
    const std::lock_guard lock(mutex);
    stats.missed += n;
  }

  /// Builds this cycle's request: the first after a connect only reads; later ones write the
  /// command and read the feedback in one function-23 transaction.
  void BuildRequest() {
    request.clear();
    current.header.transaction_id = ++transaction_id;
    current.header.unit_id = options.unit_id;
    if (!first_read_done) {
      current.pdu = modbus::ReadRequest{modbus::FunctionCode::kReadHoldingRegisters,
                                        reg::kFeedbackMirror, reg::kFeedbackCount};
    } else {
      Command command;
      {
        const std::lock_guard lock(mutex);
        command.heartbeat = ++heartbeat;
        if (desired_active) {
          command.control = control::kEnable;
          if (reset_pulse > 0) {
            command.control |= control::kReset;
            --reset_pulse;
          }
          command.setpoints = target;
        } else {
          command.control = stopped ? control::kStop : 0;
          command.setpoints = hold;
        }
      }
      const CommandRegisters registers = EncodeCommand(command);
      rw.read_address = reg::kFeedbackMirror;
      rw.read_count = reg::kFeedbackCount;
      rw.write_address = reg::kControl;
      rw.values.assign(registers.begin(), registers.end());
      current.pdu = rw;
    }
    modbus::EncodeRequest(current.header, current.pdu, request);
  }

  void Transaction() {
    BuildRequest();
    in_flight = true;
    sent = SteadyClock::now();
    deadline.expires_after(transaction_timeout);
    deadline.async_wait([this, e0 = epoch](const boost::system::error_code& e) {
      if (!e && e0 == epoch && in_flight) {
        {
          const std::lock_guard lock(mutex);
          ++stats.timeouts;
        }
        LinkLost("PLC transaction timed out");
      }
    });
    // The read is started together with the write: the answer can arrive before the write's
    // completion handler would otherwise have run.
    const auto written = [this, e0 = epoch](const boost::system::error_code& e, std::size_t /*n*/) {
      if (e0 == epoch && e) LinkLost("write to PLC failed: " + e.message());
    };
    if (tls) {
      asio::async_write(*tls, asio::buffer(request), written);
    } else {
      asio::async_write(socket, asio::buffer(request), written);
    }
    received = 0;
    ReadSome();
  }

  /// Reads until one whole ADU (by its MBAP length) has arrived.
  void ReadSome() {
    const auto buffer = asio::buffer(response.data() + received, response.size() - received);
    const auto got = [this, e0 = epoch](const boost::system::error_code& e, std::size_t n) {
      if (e0 != epoch) return;
      if (e) {
        LinkLost("read from PLC failed: " + e.message());
        return;
      }
      received += n;
      if (received < modbus::kMbapSize) {
        ReadSome();
        return;
      }
      const modbus::MbapHeader header = modbus::ReadMbap(response);
      if (header.length < 2 || header.length > 1 + modbus::kMaxPduSize) {
        LinkLost("PLC sent a frame with MBAP length " + std::to_string(header.length));
        return;
      }
      const std::size_t size = 6u + header.length;
      if (received < size) {
        ReadSome();
      } else if (received > size) {
        LinkLost("PLC sent more than one answer to one request");
      } else {
        Complete(size);
      }
    };
    if (tls) {
      tls->async_read_some(buffer, got);
    } else {
      socket.async_read_some(buffer, got);
    }
  }

  void Complete(std::size_t size) {
    const auto rtt = SteadyClock::now() - sent;
    deadline.cancel();
    in_flight = false;
    auto decoded =
        modbus::DecodeResponse(std::span<const std::uint8_t>(response.data(), size), current);
    if (const auto* error = std::get_if<modbus::FramingError>(&decoded)) {
      LinkLost("bad response from PLC: " + error->reason);
      return;
    }
    const auto& pdu = std::get<modbus::Response>(decoded).pdu;
    if (const auto* exception = std::get_if<modbus::ExceptionResponse>(&pdu)) {
      OnException(*exception);
      return;
    }
    OnFeedback(DecodeFeedback(std::get<modbus::ReadResponse>(pdu).values), rtt);
  }

  void OnException(const modbus::ExceptionResponse& exception) {
    {
      const std::lock_guard lock(mutex);
      ++stats.exceptions;
      last_exception = "PLC answered " + modbus::ExceptionName(exception.code);
    }
    if (exception.code == modbus::ExceptionCode::kServerDeviceBusy) {
      LinkLost("another client holds the PLC's write lease");
    }
  }

  void OnFeedback(const Feedback& feedback, SteadyClock::duration rtt) {
    const bool first = !first_read_done;
    first_read_done = true;
    {
      const std::lock_guard lock(mutex);
      ++stats.cycles;
      latest = FeedbackSample{feedback, SteadyClock::now(), stats.cycles};
      for (int i = 0; i < kNumAxes; ++i) hold[i] = ClampToLimits(i, feedback.joint[i]);
      if (first) {
        // (Re)connected: hold where the crane is; if it was active, re-enable from there.
        target = hold;
        if (desired_active) reset_pulse = kResetPulseCycles;
        state = desired_active ? LinkState::kActive : LinkState::kInactive;
      }
    }
    changed.notify_all();
    if (observer) observer(std::chrono::duration_cast<std::chrono::nanoseconds>(rtt));
  }

  double ClampToLimits(int axis, double value) const {
    return std::clamp(value, options.min[axis], options.max[axis]);
  }

  void LinkLost(const std::string& reason) {
    ++epoch;  // every handler of the old connection becomes a no-op
    boost::system::error_code ignored;
    deadline.cancel();
    cycle_timer.cancel();
    socket.close(ignored);
    connected = false;
    in_flight = false;
    {
      const std::lock_guard lock(mutex);
      link_reason = reason;
      if (!shutting_down) state = LinkState::kLinkLost;
      ++link_generation;
    }
    changed.notify_all();
    if (shutting_down) return;
    reconnect_timer.expires_after(backoff);
    backoff = std::min(backoff * 2, options.reconnect_max);
    reconnect_timer.async_wait([this, e0 = epoch](const boost::system::error_code& e) {
      if (!e && e0 == epoch) Connect();
    });
  }

  void Fail(const std::string& reason) {
    const std::lock_guard lock(mutex);
    link_reason = reason;
    state = LinkState::kLinkLost;
    changed.notify_all();
  }

  // ---- shared ----------------------------------------------------------------------------

  ClientOptions options;
  SteadyClock::duration period{};
  SteadyClock::duration transaction_timeout{};
  // One thread runs all socket and timer operations: the reactor needs no locking.
  asio::io_context io{BOOST_ASIO_CONCURRENCY_HINT_UNSAFE_IO};
  asio::executor_work_guard<asio::io_context::executor_type> work = asio::make_work_guard(io);
  tcp::socket socket{io};
  std::optional<asio::ssl::context> tls_context;  ///< Modbus/TCP Security, when options.tls is set
  std::unique_ptr<asio::ssl::stream<tcp::socket&>> tls;  ///< over `socket`, one per connection
  asio::steady_timer cycle_timer{io};
  asio::steady_timer deadline{io};
  asio::steady_timer reconnect_timer{io};
  std::thread thread;

  // io thread only
  std::vector<std::uint8_t> request;
  std::vector<std::uint8_t> response;
  modbus::Request current;
  modbus::ReadWriteRequest rw;
  SteadyClock::time_point next_tick{};
  SteadyClock::time_point sent{};
  std::size_t received = 0;
  std::chrono::milliseconds backoff{};
  std::uint16_t transaction_id = 0;
  std::uint64_t epoch = 0;  // bumped when a connection ends; stale handlers compare and return
  bool connected = false;
  bool in_flight = false;
  bool first_read_done = false;
  bool ever_connected = false;
  bool started = false;  // Configure() was called (it runs once per client)
  std::function<void(std::chrono::nanoseconds)> observer;

  // guarded by mutex
  mutable std::mutex mutex;
  mutable std::condition_variable changed;
  LinkState state = LinkState::kUnconfigured;
  bool desired_active = false;
  bool stopped = false;
  bool shutting_down = false;
  int reset_pulse = 0;
  std::uint16_t heartbeat = 0;
  AxisValues target{};
  AxisValues hold{};
  std::optional<FeedbackSample> latest;
  ClientStats stats;
  std::uint64_t link_generation = 0;
  std::string link_reason;
  std::string last_exception;
  RealtimeResult realtime;
};

Client::Client(ClientOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

Client::~Client() { Shutdown(); }

std::string Client::Configure(std::chrono::milliseconds timeout) {
  if (impl_->started) throw std::logic_error("PLC client: Configure() may be called only once");
  impl_->started = true;
  std::promise<void> scheduled;
  impl_->thread = std::thread([this, &scheduled] {
    RealtimeResult result = MakeThreadRealtime(impl_->options.realtime_priority);
    {
      const std::lock_guard lock(impl_->mutex);
      impl_->realtime = std::move(result);
    }
    scheduled.set_value();
    impl_->io.run();
  });
  scheduled.get_future().wait();
  asio::post(impl_->io, [this] { impl_->Connect(); });
  std::unique_lock lock(impl_->mutex);
  const bool up = impl_->changed.wait_for(lock, timeout, [this] {
    return impl_->state == LinkState::kInactive || impl_->state == LinkState::kActive;
  });
  if (up) return {};
  const std::string reason =
      impl_->link_reason.empty() ? "no answer from the PLC" : impl_->link_reason;
  lock.unlock();
  Shutdown();
  return "PLC link not configured within " + std::to_string(timeout.count()) + " ms: " + reason;
}

std::string Client::Activate(std::chrono::milliseconds timeout) {
  std::unique_lock lock(impl_->mutex);
  if (impl_->state == LinkState::kUnconfigured) {
    throw std::logic_error("PLC client: Activate() before Configure()");
  }
  if (impl_->state == LinkState::kLinkLost) return "PLC link lost: " + impl_->link_reason;
  impl_->target = impl_->hold;
  impl_->desired_active = true;
  impl_->stopped = false;
  impl_->reset_pulse = kResetPulseCycles;
  impl_->state = LinkState::kActive;
  const std::uint64_t from = impl_->stats.cycles;
  // Enabled once a feedback sample after the reset pulse says so.
  const bool enabled = impl_->changed.wait_for(lock, timeout, [&] {
    return impl_->latest && impl_->stats.cycles > from + kResetPulseCycles &&
           (impl_->latest->feedback.status & status::kEnabled) != 0;
  });
  if (enabled) return {};
  if (impl_->state == LinkState::kLinkLost) return "PLC link lost: " + impl_->link_reason;
  const std::string faults = impl_->latest ? DescribeFaults(impl_->latest->feedback) : "";
  return "PLC did not enable within " + std::to_string(timeout.count()) + " ms" +
         (faults.empty() ? "" : ": " + faults);
}

void Client::Deactivate() {
  const std::lock_guard lock(impl_->mutex);
  impl_->desired_active = false;
  impl_->stopped = true;
  if (impl_->state == LinkState::kActive) impl_->state = LinkState::kInactive;
  impl_->changed.notify_all();
}

void Client::Shutdown() {
  if (!impl_->thread.joinable()) return;
  {
    // A last stop command goes out with the next cycle or two before the link closes.
    std::unique_lock lock(impl_->mutex);
    const bool was_active = impl_->desired_active;
    impl_->desired_active = false;
    impl_->stopped = true;
    if (was_active && impl_->state == LinkState::kActive) {
      const std::uint64_t from = impl_->stats.cycles;
      impl_->changed.wait_for(lock, std::chrono::milliseconds(100),
                              [&] { return impl_->stats.cycles >= from + 2; });
    }
    impl_->shutting_down = true;
    impl_->state = LinkState::kUnconfigured;
  }
  asio::post(impl_->io, [this] {
    boost::system::error_code ignored;
    ++impl_->epoch;
    impl_->cycle_timer.cancel();
    impl_->deadline.cancel();
    impl_->reconnect_timer.cancel();
    impl_->socket.close(ignored);
    impl_->connected = false;
    impl_->work.reset();
  });
  impl_->thread.join();
  impl_->changed.notify_all();
}

void Client::SetTarget(const AxisValues& target) {
  for (int i = 0; i < kNumAxes; ++i) {
    const double v = target[i];
    if (!std::isfinite(v) || v < impl_->options.min[i] || v > impl_->options.max[i]) {
      std::ostringstream message;
      message << "PLC setpoint for " << AxisName(i) << " = " << v << " is outside its limits ["
              << impl_->options.min[i] << ", " << impl_->options.max[i] << "]; nothing was sent";
      throw std::invalid_argument(message.str());
    }
  }
  const std::lock_guard lock(impl_->mutex);
  impl_->target = target;
}

AxisValues Client::target() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->target;
}

std::optional<FeedbackSample> Client::LatestFeedback() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->latest;
}

LinkState Client::state() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->state;
}

ClientStats Client::stats() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->stats;
}

RealtimeResult Client::realtime() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->realtime;
}

void Client::SetTransactionObserver(std::function<void(std::chrono::nanoseconds)> observer) {
  if (impl_->thread.joinable()) {
    throw std::logic_error("PLC client: set the transaction observer before Configure()");
  }
  impl_->observer = std::move(observer);
}

WaitOutcome Client::WaitInPosition(const AxisValues& tolerance, std::chrono::milliseconds dwell,
                                   std::chrono::milliseconds timeout) const {
  const auto deadline = SteadyClock::now() + timeout;
  std::unique_lock lock(impl_->mutex);
  const std::uint64_t generation = impl_->link_generation;
  // When the axes entered the tolerance band; max() while outside it.
  SteadyClock::time_point inside_since = SteadyClock::time_point::max();
  std::uint64_t seen_cycle = 0;
  while (true) {
    if (impl_->link_generation != generation || impl_->state == LinkState::kLinkLost) {
      return {WaitResult::kLinkLost, "PLC link lost: " + impl_->link_reason};
    }
    if (!impl_->desired_active) return {WaitResult::kNotActive, "PLC client is not active"};
    if (impl_->latest && impl_->latest->cycle != seen_cycle) {
      seen_cycle = impl_->latest->cycle;
      const Feedback& f = impl_->latest->feedback;
      if (impl_->reset_pulse == 0 && (f.status & status::kFaults) != 0) {
        return {WaitResult::kFault, DescribeFaults(f)};
      }
      bool inside = true;
      for (int i = 0; i < kNumAxes; ++i) {
        inside = inside && std::abs(f.joint[i] - impl_->target[i]) <= tolerance[i];
      }
      if (!inside) {
        inside_since = SteadyClock::time_point::max();
      } else if (inside_since == SteadyClock::time_point::max()) {
        inside_since = impl_->latest->received;
      }
      if (inside && impl_->latest->received - inside_since >= dwell) {
        return {WaitResult::kInPosition, {}};
      }
    }
    if (impl_->changed.wait_until(lock, deadline) == std::cv_status::timeout) {
      std::ostringstream reason;
      reason << "not in position within " << timeout.count() << " ms";
      if (impl_->latest) {
        int worst = 0;
        double worst_error = -1.0;
        for (int i = 0; i < kNumAxes; ++i) {
          const double e = std::abs(impl_->latest->feedback.joint[i] - impl_->target[i]);
          if (e - tolerance[i] > worst_error) {
            worst_error = e - tolerance[i];
            worst = i;
          }
        }
        reason << "; " << AxisName(worst) << " is "
               << std::abs(impl_->latest->feedback.joint[worst] - impl_->target[worst])
               << " from its target";
      }
      return {WaitResult::kTimeout, reason.str()};
    }
  }
}

}  // namespace cranepick::plc
