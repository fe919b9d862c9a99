#include "plc/tls.h"

#include <stdexcept>
#include <system_error>

#include <openssl/bio.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

namespace cranepick::plc {

namespace ssl = boost::asio::ssl;

namespace {

void NeedFile(const std::filesystem::path& path, const std::string& what) {
  std::error_code ec;
  if (path.empty()) throw std::runtime_error("Modbus/TCP Security: no " + what + " given");
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw std::runtime_error("Modbus/TCP Security: " + what + " " + path.string() +
                             ": no such file");
  }
}

}  // namespace

TlsSettings TlsFolder(const std::filesystem::path& folder) {
  return {folder / "ca.pem", folder / "cert.pem", folder / "key.pem"};
}

ssl::context MakeTlsContext(const TlsSettings& settings, TlsSide side) {
  NeedFile(settings.ca_file, "CA file");
  NeedFile(settings.certificate_file, "certificate");
  NeedFile(settings.private_key_file, "private key");
  ssl::context context(side == TlsSide::kServer ? ssl::context::tls_server
                                                : ssl::context::tls_client);
  context.set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                      ssl::context::no_sslv3 | ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 |
                      ssl::context::single_dh_use);
  SSL_CTX_set_min_proto_version(context.native_handle(), TLS1_2_VERSION);
  const auto load = [](const std::string& what, const std::filesystem::path& path,
                       const auto& call) {
    try {
      call();
    } catch (const boost::system::system_error& e) {
      throw std::runtime_error("Modbus/TCP Security: " + what + " " + path.string() + ": " +
                               e.code().message());
    }
  };
  load("CA file", settings.ca_file, [&] { context.load_verify_file(settings.ca_file.string()); });
  load("certificate", settings.certificate_file,
       [&] { context.use_certificate_chain_file(settings.certificate_file.string()); });
  boost::system::error_code key_error;
  context.use_private_key_file(settings.private_key_file.string(), ssl::context::pem, key_error);
  if (key_error || SSL_CTX_check_private_key(context.native_handle()) != 1) {
    throw std::runtime_error("Modbus/TCP Security: private key " +
                             settings.private_key_file.string() + " is not the key of " +
                             settings.certificate_file.string() +
                             (key_error ? " (" + key_error.message() + ")" : std::string()));
  }
  context.set_verify_mode(ssl::verify_peer | ssl::verify_fail_if_no_peer_cert);
  // The peer's certificate must be meant for its end of the link (extended key usage).
  X509_VERIFY_PARAM* param = SSL_CTX_get0_param(context.native_handle());
  X509_VERIFY_PARAM_set_purpose(
      param, side == TlsSide::kServer ? X509_PURPOSE_SSL_CLIENT : X509_PURPOSE_SSL_SERVER);
  return context;
}

std::string PeerSubject(SSL* ssl) {
  X509* peer = SSL_get1_peer_certificate(ssl);
  if (peer == nullptr) return "";
  BIO* bio = BIO_new(BIO_s_mem());
  X509_NAME_print_ex(bio, X509_get_subject_name(peer), 0, XN_FLAG_RFC2253);
  char* data = nullptr;
  const long n = BIO_get_mem_data(bio, &data);  // NOLINT(google-runtime-int): OpenSSL's type
  std::string subject(data, static_cast<std::size_t>(n));
  BIO_free(bio);
  X509_free(peer);
  return subject;
}

}  // namespace cranepick::plc
