// Interoperability with an independent Modbus implementation (libmodbus): its client against the
// emulator, and cranepick's client against a libmodbus server.

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include "plc/client.h"
#include "plc/emulator/emulator_server.h"
#include "plc/emulator/plc_core.h"
#include "tests/plc/plc_test_support.h"

namespace cranepick::plc {
namespace {

using namespace std::chrono_literals;
using testing::kDeg;

struct ModbusDeleter {
  void operator()(modbus_t* ctx) const {
    modbus_close(ctx);
    modbus_free(ctx);
  }
};
using ModbusContext = std::unique_ptr<modbus_t, ModbusDeleter>;

/// The register map's float order (ABCD: high word first), written by hand here. Debian 12's
/// libmodbus 3.1.6 reads ABCD correctly with modbus_get_float_abcd, but its
/// modbus_set_float_abcd swaps the bytes of each word on little-endian hosts (observed; see
/// plc/REGISTERS.md), so the tests do not use it.
void SetFloatAbcd(float value, std::uint16_t* registers) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &value, sizeof(bits));
  registers[0] = static_cast<std::uint16_t>(bits >> 16);
  registers[1] = static_cast<std::uint16_t>(bits & 0xffff);
  EXPECT_EQ(modbus_get_float_abcd(registers), value);
}

ModbusContext Connect(std::uint16_t port) {
  ModbusContext ctx(modbus_new_tcp("127.0.0.1", port));
  if (!ctx || modbus_connect(ctx.get()) != 0) {
    ADD_FAILURE() << "libmodbus cannot connect: " << modbus_strerror(errno);
    return nullptr;
  }
  modbus_set_slave(ctx.get(), 1);
  return ctx;
}

class LibmodbusClientTest : public ::testing::Test {
 protected:
  LibmodbusClientTest() : core_(config_, testing::StartPose()), server_(core_, "127.0.0.1", 0) {
    runner_.Start();
    server_.Start();
  }
  ~LibmodbusClientTest() override {
    server_.Stop();
    runner_.Stop();
  }
  PlcConfig config_ = testing::DefaultPlcConfig();
  PlcCore core_;
  EmulatorServer server_;
  ScanRunner runner_{core_};
};

TEST_F(LibmodbusClientTest, ReadsTheFeedbackWithItsOwnFloatDecoding) {
  const ModbusContext ctx = Connect(server_.port());
  ASSERT_TRUE(ctx);
  std::vector<std::uint16_t> input(reg::kFeedbackCount);
  ASSERT_EQ(modbus_read_input_registers(ctx.get(), 0, reg::kFeedbackCount, input.data()),
            reg::kFeedbackCount)
      << modbus_strerror(errno);
  // libmodbus's ABCD float decoding agrees with the register map's word order.
  for (int i = 0; i < kNumAxes; ++i) {
    const float joint = modbus_get_float_abcd(&input[reg::kMeasuredJoint + 2 * i]);
    EXPECT_NEAR(joint, testing::StartPose()[i], 3 * config_.axes[i].hydraulics.in_position)
        << AxisName(i);
  }
  // The holding-register mirror carries the same block.
  std::vector<std::uint16_t> mirror(reg::kFeedbackCount);
  ASSERT_EQ(
      modbus_read_registers(ctx.get(), reg::kFeedbackMirror, reg::kFeedbackCount, mirror.data()),
      reg::kFeedbackCount);
  EXPECT_EQ(DecodeFeedback(mirror).fault_axis, 0xffff);
}

TEST_F(LibmodbusClientTest, WritesCommandsAndMovesTheCrane) {
  const ModbusContext ctx = Connect(server_.port());
  ASSERT_TRUE(ctx);
  AxisValues target = testing::StartPose();
  target[0] = 5 * kDeg;
  std::vector<std::uint16_t> feedback(reg::kFeedbackCount);
  std::uint16_t heartbeat = 0;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  bool reached = false;
  // This loop writes every 10 ms; a loaded machine (ctest -j2 on 2 cores) can stall it past the
  // PLC's 200 ms watchdog, whose trip is latched: the next write then resets it, as a client must.
  bool reset = false;
  while (!reached && std::chrono::steady_clock::now() < deadline) {
    std::vector<std::uint16_t> command(reg::kCommandCount);
    command[reg::kControl] = reset ? (control::kEnable | control::kReset) : control::kEnable;
    command[reg::kHeartbeat] = ++heartbeat;
    for (int i = 0; i < kNumAxes; ++i) {
      SetFloatAbcd(static_cast<float>(target[i]), &command[reg::kSetpoints + 2 * i]);
    }
    // Function 23, as cranepick's client uses it.
    ASSERT_EQ(modbus_write_and_read_registers(ctx.get(), reg::kControl, reg::kCommandCount,
                                              command.data(), reg::kFeedbackMirror,
                                              reg::kFeedbackCount, feedback.data()),
              reg::kFeedbackCount)
        << modbus_strerror(errno);
    const std::uint16_t state = DecodeFeedback(feedback).status;
    reached = (state & status::kAllInPosition) != 0 && (state & status::kEnabled) != 0;
    reset = (state & status::kWatchdogTripped) != 0;
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(reached);
  EXPECT_NEAR(core_.true_joints()[0], target[0], config_.axes[0].hydraulics.in_position);
  // Function 3 reads back exactly what was written.
  std::vector<std::uint16_t> back(reg::kCommandCount);
  ASSERT_EQ(modbus_read_registers(ctx.get(), 0, reg::kCommandCount, back.data()),
            reg::kCommandCount);
  EXPECT_EQ(back[reg::kHeartbeat], heartbeat);
  EXPECT_FLOAT_EQ(modbus_get_float_abcd(&back[reg::kSetpoints]), static_cast<float>(target[0]));
}

TEST_F(LibmodbusClientTest, ExceptionsArriveAsLibmodbusErrors) {
  const ModbusContext ctx = Connect(server_.port());
  ASSERT_TRUE(ctx);
  std::vector<std::uint16_t> command(reg::kCommandCount);
  const Command current = core_.command();
  const CommandRegisters encoded = EncodeCommand(current);
  std::copy(encoded.begin(), encoded.end(), command.begin());
  SetFloatAbcd(static_cast<float>(80 * kDeg), &command[reg::kSetpoints + 2]);  // boom
  EXPECT_EQ(modbus_write_registers(ctx.get(), 0, reg::kCommandCount, command.data()), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  EXPECT_NEAR(core_.command().setpoints[1], current.setpoints[1], 1e-9);  // unchanged
  std::vector<std::uint16_t> out(10);
  EXPECT_EQ(modbus_read_registers(ctx.get(), 20, 10, out.data()), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(ctx.get(), 0, 1), -1);  // function 6 is not served
  EXPECT_EQ(errno, EMBXILFUN);
}

/// A plain libmodbus server: a register store that answers whatever libmodbus answers.
class LibmodbusServer {
 public:
  LibmodbusServer() : ctx_(modbus_new_tcp("127.0.0.1", 0)) {
    mapping_ = modbus_mapping_new(0, 0, reg::kFeedbackMirror + reg::kFeedbackCount, 0);
    listen_ = modbus_tcp_listen(ctx_.get(), 1);
    sockaddr_in address{};
    socklen_t size = sizeof(address);
    getsockname(listen_, reinterpret_cast<sockaddr*>(&address), &size);
    port_ = ntohs(address.sin_port);
  }
  ~LibmodbusServer() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (listen_ >= 0) close(listen_);
    modbus_mapping_free(mapping_);
  }
  LibmodbusServer(const LibmodbusServer&) = delete;
  LibmodbusServer& operator=(const LibmodbusServer&) = delete;

  void Start() {
    thread_ = std::thread([this] {
      int listen = listen_;
      if (modbus_tcp_accept(ctx_.get(), &listen) < 0) return;
      std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
      while (!stop_) {
        // Poll so that the thread notices stop_.
        fd_set read_set;
        FD_ZERO(&read_set);
        FD_SET(modbus_get_socket(ctx_.get()), &read_set);
        timeval timeout{0, 20000};
        if (select(modbus_get_socket(ctx_.get()) + 1, &read_set, nullptr, nullptr, &timeout) <= 0) {
          continue;
        }
        const std::lock_guard lock(mutex_);
        const int size = modbus_receive(ctx_.get(), query.data());
        if (size < 0) break;
        if (size > 0) modbus_reply(ctx_.get(), query.data(), size, mapping_);
      }
    });
  }
  std::uint16_t port() const { return port_; }
  /// Runs `f` on the register table under the server's lock.
  template <typename F>
  void WithRegisters(F f) {
    const std::lock_guard lock(mutex_);
    f(mapping_->tab_registers);
  }

 private:
  ModbusContext ctx_;
  modbus_mapping_t* mapping_ = nullptr;
  int listen_ = -1;
  std::uint16_t port_ = 0;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::thread thread_;
};

TEST(CranepickClientOnLibmodbusServer, RunsItsCycleAgainstAnIndependentServer) {
  LibmodbusServer server;
  // What a PLC would report: enabled, at the start pose.
  Feedback feedback;
  feedback.status = status::kEnabled;
  feedback.joint = testing::StartPose();
  feedback.scan_counter = 4711;
  const FeedbackRegisters encoded = EncodeFeedback(feedback);
  server.WithRegisters([&](std::uint16_t* r) {
    std::copy(encoded.begin(), encoded.end(), r + reg::kFeedbackMirror);
  });
  server.Start();

  const PlcConfig config = testing::DefaultPlcConfig();
  Client client(testing::OptionsFor(config, server.port()));
  ASSERT_EQ(client.Configure(5s), "");
  ASSERT_EQ(client.Activate(5s), "");
  const auto sample = client.LatestFeedback();
  ASSERT_TRUE(sample.has_value());
  EXPECT_EQ(sample->feedback.scan_counter, 4711u);
  EXPECT_NEAR(sample->feedback.joint[1], testing::StartPose()[1], 1e-6);

  AxisValues target = testing::StartPose();
  target[2] = -50 * kDeg;
  client.SetTarget(target);
  std::uint16_t first_heartbeat = 0;
  server.WithRegisters([&](std::uint16_t* r) { first_heartbeat = r[reg::kHeartbeat]; });
  std::this_thread::sleep_for(200ms);  // about 20 cycles at 100 Hz
  server.WithRegisters([&](std::uint16_t* r) {
    const Command written = DecodeCommand(std::span<const std::uint16_t>(r, reg::kCommandCount));
    EXPECT_TRUE(written.control & control::kEnable);
    EXPECT_NEAR(written.setpoints[2], target[2], 1e-6);
    EXPECT_GE(static_cast<std::uint16_t>(written.heartbeat - first_heartbeat), 10);
  });
  EXPECT_GE(client.stats().cycles, 10u);
  EXPECT_EQ(client.stats().exceptions, 0u);
  client.Shutdown();
}

}  // namespace
}  // namespace cranepick::plc
