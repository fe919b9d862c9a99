#pragma once

/// @file
/// Modbus/TCP Security (the Modbus Organization's TLS profile of Modbus/TCP, "MB-TLS"): TLS 1.2
/// or newer on port 802, both ends authenticated by X.509 certificates of the site's PLC-link CA
/// (docs/security.md, "Modbus/TCP Security"). The client and the emulator build their
/// asio::ssl::context here, so both ends apply one profile.

#include <filesystem>
#include <string>

#include <boost/asio/ssl/context.hpp>

namespace cranepick::plc {

/// The default port of Modbus/TCP Security.
inline constexpr std::uint16_t kModbusTlsPort = 802;

/// The certificate files of one end of the link (PEM). Empty ca_file: plain Modbus/TCP.
struct TlsSettings {
  std::filesystem::path ca_file;           ///< the CA that signs the peer's certificate
  std::filesystem::path certificate_file;  ///< this end's certificate
  std::filesystem::path private_key_file;  ///< its private key (unencrypted)

  bool enabled() const { return !ca_file.empty(); }
};

/// The files of a folder that `cranepick-pki tls` made: ca.pem, cert.pem, key.pem.
TlsSettings TlsFolder(const std::filesystem::path& folder);

/// Which end a context is for: the server (PLC) requires a client certificate with the
/// clientAuth purpose, the client one with serverAuth.
enum class TlsSide { kClient, kServer };

/// A TLS context per the profile: TLS 1.2 or newer, peer verification required (no certificate,
/// one of another CA, or one of the wrong purpose fails the handshake), this end's certificate
/// and key loaded and matching. Throws std::runtime_error naming the file and the problem.
boost::asio::ssl::context MakeTlsContext(const TlsSettings& settings, TlsSide side);

/// The subject of the peer's certificate after a handshake ("CN=…,O=…"), or "" when none.
std::string PeerSubject(SSL* ssl);

}  // namespace cranepick::plc
