// Modbus/TCP Security (plc/tls.h): cranepick's client against the emulated PLC serving TLS
// only, over loopback TCP, with certificates that cranepick-pki makes for the test. The
// independent TLS peer (pymodbus) is tests/plc/modbus_tls_interop.py.

#include <chrono>
#include <memory>
#include <string>
#include <utility>  // Boost 1.74's asio uses std::exchange without including it
#include <vector>

#include <boost/asio.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "bench/pki_site.h"
#include "plc/client.h"
#include "plc/emulator/emulator_server.h"
#include "plc/emulator/plc_core.h"
#include "plc/tls.h"
#include "tests/plc/plc_test_support.h"
#include "tests/test_support.h"

namespace cranepick::plc {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;
using testing::kDeg;
namespace fs = std::filesystem;

// Two sites: ours (the PLC's server certificate, the crane PC's client certificate, and the
// PLC's certificate used the wrong way round) and a stranger's client certificate.
class Certificates {
 public:
  Certificates() {
    const std::string ours = Site().string();
    const std::string other = (dir_ / "other").string();
    RunPki({{"init", ours, "--site", "tls test"},
            {"tls", ours, "plc", "server", "--ip", "127.0.0.1"},
            {"tls", ours, "cranepc", "client"},
            {"init", other, "--site", "stranger"},
            {"tls", other, "cranepc", "client"}},
           dir_ / "pki.log");
  }
  fs::path Site() const { return dir_ / "site"; }
  TlsSettings Ours(const std::string& name) const { return TlsFolder(Site() / "tls" / name); }
  // A stranger who trusts our CA (its certificate is public): only the PLC's check stops it.
  TlsSettings Stranger() const {
    TlsSettings stranger = TlsFolder(dir_ / "other" / "tls" / "cranepc");
    stranger.ca_file = Site() / "tls" / "plc" / "ca.pem";
    return stranger;
  }

 private:
  cranepick::testing::TempDir dir_;
};

const Certificates& Certs() {
  static const Certificates certificates;
  return certificates;
}

struct TlsEmulator {
  explicit TlsEmulator(const PlcConfig& config)
      : core(config, testing::StartPose()),
        server(core, "127.0.0.1", 0, Certs().Ours("plc")),
        runner(core) {
    runner.Start();
    server.Start();
  }
  ~TlsEmulator() {
    server.Stop();
    runner.Stop();
  }
  PlcCore core;
  EmulatorServer server;
  ScanRunner runner;
};

class PlcTlsTest : public ::testing::Test {
 protected:
  ClientOptions Options(const TlsSettings& tls) const {
    ClientOptions options = testing::OptionsFor(config_, emulator_.server.port());
    options.tls = tls;
    options.connect_timeout = 2s;
    return options;
  }
  // The PLC's command registers are still what they were at start: nothing was written.
  void ExpectNothingWritten() const {
    const Command command = emulator_.core.command();
    EXPECT_EQ(command.control, 0);
    EXPECT_EQ(command.heartbeat, 0);
  }

  PlcConfig config_ = testing::DefaultPlcConfig();
  TlsEmulator emulator_{config_};
};

TEST_F(PlcTlsTest, TheCranePcsCertificateDrivesTheCrane) {
  ASSERT_TRUE(emulator_.server.tls());
  Client client(Options(Certs().Ours("cranepc")));
  ASSERT_EQ(client.Configure(5s), "");
  ASSERT_EQ(client.Activate(5s), "");
  AxisValues target = testing::StartPose();
  target[0] = 10 * kDeg;
  client.SetTarget(target);
  const WaitOutcome outcome = client.WaitInPosition(testing::Tolerances(config_), 200ms, 15s);
  ASSERT_TRUE(outcome.ok()) << outcome.reason;
  EXPECT_NEAR(emulator_.core.feedback().joint[0], 10 * kDeg,
              config_.axes[0].hydraulics.in_position);
  EXPECT_EQ(emulator_.server.refused_handshakes(), 0);
  client.Shutdown();
}

TEST_F(PlcTlsTest, AStrangersCertificateIsRefusedAndWritesNothing) {
  Client client(Options(Certs().Stranger()));
  const std::string why = client.Configure(3s);
  EXPECT_THAT(why, HasSubstr("unknown ca"));  // TLS 1.3: the PLC's alert comes with the first read
  EXPECT_TRUE(
      cranepick::testing::WaitFor([&] { return emulator_.server.refused_handshakes() >= 1; }, 5s));
  ExpectNothingWritten();
}

TEST_F(PlcTlsTest, TheServersOwnCertificateIsNoClientCertificate) {
  Client client(Options(Certs().Ours("plc")));  // serverAuth only: the wrong purpose
  EXPECT_NE(client.Configure(3s), "");
  EXPECT_TRUE(
      cranepick::testing::WaitFor([&] { return emulator_.server.refused_handshakes() >= 1; }, 5s));
  ExpectNothingWritten();
}

TEST_F(PlcTlsTest, APlaintextClientOnTheTlsPortWritesNothing) {
  Client client(Options({}));  // plain Modbus/TCP
  EXPECT_NE(client.Configure(3s), "");
  client.Shutdown();
  // and a raw Modbus write of the control word, straight onto the socket
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket socket(io);
  socket.connect({boost::asio::ip::make_address("127.0.0.1"), emulator_.server.port()});
  const std::vector<std::uint8_t> write_control = {0x00, 0x01, 0x00, 0x00, 0x00, 0x06,
                                                   0x01, 0x06, 0x00, 0x00, 0x00, 0x03};
  boost::asio::write(socket, boost::asio::buffer(write_control));
  std::vector<std::uint8_t> answer(64);
  boost::system::error_code error;
  socket.read_some(boost::asio::buffer(answer), error);  // the server closes: no Modbus answer
  EXPECT_TRUE(error) << "the TLS port answered a plaintext Modbus request";
  EXPECT_TRUE(
      cranepick::testing::WaitFor([&] { return emulator_.server.refused_handshakes() >= 1; }, 10s));
  ExpectNothingWritten();
}

TEST_F(PlcTlsTest, UnusableFilesAreNamed) {
  TlsSettings missing = Certs().Ours("cranepc");
  missing.private_key_file = "/nonexistent/key.pem";
  try {
    Client client(Options(missing));
    ADD_FAILURE() << "a client without its key was made";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("private key /nonexistent/key.pem: no such file"));
  }
  TlsSettings mixed = Certs().Ours("cranepc");
  mixed.private_key_file = Certs().Ours("plc").private_key_file;
  try {
    Client client(Options(mixed));
    ADD_FAILURE() << "a client with another certificate's key was made";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("is not the key of"));
  }
}

}  // namespace
}  // namespace cranepick::plc
