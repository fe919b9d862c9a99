#include "messaging/dds_security.h"

#include <cstdlib>
#include <ctime>
#include <fstream>
#include <memory>
#include <regex>
#include <system_error>
#include <vector>

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <openssl/x509_vfy.h>

#ifndef CRANEPICK_DDS_SECURITY_PLUGIN_DIR
#error "the build sets CRANEPICK_DDS_SECURITY_PLUGIN_DIR (messaging/CMakeLists.txt)"
#endif

namespace cranepick::dds {

namespace fs = std::filesystem;

namespace {

template <typename T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using X509Ptr = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using CrlPtr = std::unique_ptr<X509_CRL, Deleter<X509_CRL, X509_CRL_free>>;
using KeyPtr = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using BioPtr = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using StorePtr = std::unique_ptr<X509_STORE, Deleter<X509_STORE, X509_STORE_free>>;
using StoreCtxPtr = std::unique_ptr<X509_STORE_CTX, Deleter<X509_STORE_CTX, X509_STORE_CTX_free>>;

void FreeOpenSslString(char* p) { OPENSSL_free(p); }

std::string OpenSslReason() {
  const unsigned long e = ERR_get_error();  // NOLINT(google-runtime-int): OpenSSL's type
  ERR_clear_error();
  if (e == 0) return "no PEM data";
  char text[256];
  ERR_error_string_n(e, text, sizeof text);
  return text;
}

std::string ReadFile(const fs::path& path, const std::string& what) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw SecurityError("DDS Security: " + what + " " + path.string() +
                        ": no such file (make the folder with cranepick-pki enrol)");
  }
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) {
    throw SecurityError("DDS Security: " + what + " " + path.string() + ": cannot be read");
  }
  if (bytes.empty()) throw SecurityError("DDS Security: " + what + " " + path.string() + ": empty");
  return bytes;
}

BioPtr MemoryBio(const std::string& bytes) {
  return BioPtr(BIO_new_mem_buf(bytes.data(), static_cast<int>(bytes.size())));
}

X509Ptr ReadCertificate(const fs::path& path, const std::string& what) {
  const std::string bytes = ReadFile(path, what);
  X509Ptr cert(PEM_read_bio_X509(MemoryBio(bytes).get(), nullptr, nullptr, nullptr));
  if (!cert) {
    throw SecurityError("DDS Security: " + what + " " + path.string() +
                        ": not a PEM certificate (" + OpenSslReason() + ")");
  }
  return cert;
}

std::chrono::system_clock::time_point ToTimePoint(const ASN1_TIME* t) {
  std::tm tm{};
  if (ASN1_TIME_to_tm(t, &tm) != 1) return {};
  return std::chrono::system_clock::from_time_t(timegm(&tm));
}

std::string Subject(X509* cert) {
  const BioPtr bio(BIO_new(BIO_s_mem()));
  X509_NAME_print_ex(bio.get(), X509_get_subject_name(cert), 0, XN_FLAG_RFC2253);
  char* data = nullptr;
  const long n = BIO_get_mem_data(bio.get(), &data);  // NOLINT(google-runtime-int): OpenSSL's
  return std::string(data, static_cast<std::size_t>(n));
}

std::string Serial(X509* cert) {
  const ASN1_INTEGER* serial = X509_get0_serialNumber(cert);
  std::unique_ptr<BIGNUM, Deleter<BIGNUM, BN_free>> bn(ASN1_INTEGER_to_BN(serial, nullptr));
  if (!bn) return "?";
  std::unique_ptr<char, Deleter<char, FreeOpenSslString>> hex(BN_bn2hex(bn.get()));
  return hex ? std::string(hex.get()) : "?";
}

// Verifies `cert` against the site's CA (and CRL) at `now`; throws naming the reason.
void Verify(X509* cert, X509* ca, X509_CRL* crl, std::chrono::system_clock::time_point now,
            const SecurityFiles& files, const IdentityInfo& info) {
  const StorePtr store(X509_STORE_new());
  X509_STORE_add_cert(store.get(), ca);
  if (crl != nullptr) {
    X509_STORE_add_crl(store.get(), crl);
    X509_STORE_set_flags(store.get(), X509_V_FLAG_CRL_CHECK);
  }
  const StoreCtxPtr ctx(X509_STORE_CTX_new());
  X509_STORE_CTX_init(ctx.get(), store.get(), cert, nullptr);
  X509_STORE_CTX_set_time(ctx.get(), 0, std::chrono::system_clock::to_time_t(now));
  if (X509_verify_cert(ctx.get()) == 1) return;
  const int error = X509_STORE_CTX_get_error(ctx.get());
  const std::string cert_name = "identity certificate " + files.identity_certificate.string() +
                                " (" + info.subject + ", serial " + info.serial + ")";
  switch (error) {
    case X509_V_ERR_CERT_HAS_EXPIRED:
      throw SecurityError("DDS Security: " + cert_name + " expired on " +
                          FormatUtc(info.not_after) + " (cranepick-pki renew)");
    case X509_V_ERR_CERT_NOT_YET_VALID:
      throw SecurityError("DDS Security: " + cert_name + " is not valid before " +
                          FormatUtc(info.not_before));
    case X509_V_ERR_CERT_REVOKED:
      throw SecurityError("DDS Security: " + cert_name + " is revoked by " + files.crl.string());
    case X509_V_ERR_CRL_HAS_EXPIRED:
      throw SecurityError("DDS Security: CRL " + files.crl.string() +
                          " is out of date (cranepick-pki revoke refreshes it)");
    default:
      throw SecurityError("DDS Security: " + cert_name + " does not verify against " +
                          files.identity_ca.string() + ": " + X509_verify_cert_error_string(error));
  }
}

std::string FileUri(const fs::path& path) { return "file:" + path.string(); }

}  // namespace

fs::path DefaultSecurityPluginDir() { return CRANEPICK_DDS_SECURITY_PLUGIN_DIR; }

std::string FormatUtc(std::chrono::system_clock::time_point t) {
  const std::time_t seconds = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return text;
}

ParticipantSecurity ParticipantSecurity::FromFolder(const fs::path& folder,
                                                    std::chrono::system_clock::time_point now,
                                                    const fs::path& plugin_dir) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) {
    throw SecurityError("DDS Security: participant folder " + folder.string() +
                        ": no such folder (cranepick-pki enrol makes it)");
  }
  const fs::path dir = fs::absolute(folder);
  ParticipantSecurity s;
  s.plugin_dir_ = plugin_dir;
  s.files_ = {dir / "identity_ca.pem",
              dir / "identity.pem",
              dir / "identity.key",
              dir / "permissions_ca.pem",
              dir / "governance.p7s",
              dir / "permissions.p7s",
              fs::exists(dir / "crl.pem", ec) ? dir / "crl.pem" : fs::path()};
  for (const char* plugin :
       {"libdds_security_auth.so", "libdds_security_ac.so", "libdds_security_crypto.so"}) {
    if (!fs::is_regular_file(plugin_dir / plugin, ec)) {
      throw SecurityError("DDS Security: plugin " + (plugin_dir / plugin).string() +
                          " is missing (package libddsc0debian)");
    }
  }
  const X509Ptr ca = ReadCertificate(s.files_.identity_ca, "identity CA");
  const X509Ptr cert = ReadCertificate(s.files_.identity_certificate, "identity certificate");
  ReadCertificate(s.files_.permissions_ca, "permissions CA");
  ReadFile(s.files_.governance, "governance");
  ReadFile(s.files_.permissions, "permissions");
  const std::string key_bytes = ReadFile(s.files_.private_key, "private key");
  const KeyPtr key(PEM_read_bio_PrivateKey(MemoryBio(key_bytes).get(), nullptr, nullptr, nullptr));
  if (!key) {
    throw SecurityError("DDS Security: private key " + s.files_.private_key.string() +
                        ": not an unencrypted PEM key (" + OpenSslReason() + ")");
  }
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    ERR_clear_error();
    throw SecurityError("DDS Security: private key " + s.files_.private_key.string() +
                        " is not the key of " + s.files_.identity_certificate.string());
  }
  CrlPtr crl;
  if (!s.files_.crl.empty()) {
    const std::string crl_bytes = ReadFile(s.files_.crl, "CRL");
    crl.reset(PEM_read_bio_X509_CRL(MemoryBio(crl_bytes).get(), nullptr, nullptr, nullptr));
    if (!crl) {
      throw SecurityError("DDS Security: CRL " + s.files_.crl.string() + ": not a PEM CRL (" +
                          OpenSslReason() + ")");
    }
  }
  s.identity_ = {Subject(cert.get()), Serial(cert.get()),
                 ToTimePoint(X509_get0_notBefore(cert.get())),
                 ToTimePoint(X509_get0_notAfter(cert.get()))};
  Verify(cert.get(), ca.get(), crl.get(), now, s.files_, s.identity_);
  return s;
}

void ParticipantSecurity::Apply(dds_qos_t* qos) const {
  struct Plugin {
    const char* prefix;
    const char* library;
    const char* init;
    const char* finalize;
  };
  for (const Plugin& p :
       {Plugin{"dds.sec.auth", "libdds_security_auth.so", "init_authentication",
               "finalize_authentication"},
        Plugin{"dds.sec.access", "libdds_security_ac.so", "init_access_control",
               "finalize_access_control"},
        Plugin{"dds.sec.crypto", "libdds_security_crypto.so", "init_crypto", "finalize_crypto"}}) {
    const std::string prefix = p.prefix;
    dds_qset_prop(qos, (prefix + ".library.path").c_str(), (plugin_dir_ / p.library).c_str());
    dds_qset_prop(qos, (prefix + ".library.init").c_str(), p.init);
    dds_qset_prop(qos, (prefix + ".library.finalize").c_str(), p.finalize);
  }
  dds_qset_prop(qos, "dds.sec.auth.identity_ca", FileUri(files_.identity_ca).c_str());
  dds_qset_prop(qos, "dds.sec.auth.identity_certificate",
                FileUri(files_.identity_certificate).c_str());
  dds_qset_prop(qos, "dds.sec.auth.private_key", FileUri(files_.private_key).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions_ca", FileUri(files_.permissions_ca).c_str());
  dds_qset_prop(qos, "dds.sec.access.governance", FileUri(files_.governance).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions", FileUri(files_.permissions).c_str());
  if (!files_.crl.empty()) {
    dds_qset_prop(qos, "org.eclipse.cyclonedds.sec.auth.crl", FileUri(files_.crl).c_str());
  }
}

std::string ParticipantSecurity::Describe() const {
  return "DDS Security on: identity " + identity_.subject + " (serial " + identity_.serial +
         "), valid until " + FormatUtc(identity_.not_after) + (files_.crl.empty() ? "" : ", CRL") +
         ", governance " + files_.governance.string();
}

namespace {

std::vector<std::string> SplitUri(std::string_view uri) {
  // Inline XML may hold commas inside attribute values, but never between elements that we
  // read, and file URIs do not hold commas in cranepick's deployments (docs/security.md).
  std::vector<std::string> parts;
  std::string part;
  int depth = 0;
  for (const char c : uri) {
    if (c == '<') ++depth;
    if (c == '>') --depth;
    if (c == ',' && depth == 0) {
      parts.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  parts.push_back(part);
  return parts;
}

bool IsLoopbackName(const std::string& name) {
  return name == "lo" || name == "localhost" || name.rfind("127.", 0) == 0 || name == "::1";
}

}  // namespace

bool LoopbackOnlyProfile(std::string_view cyclonedds_uri) {
  std::string xml;
  for (std::string part : SplitUri(cyclonedds_uri)) {
    part.erase(0, part.find_first_not_of(" \t\n"));
    if (part.empty()) continue;
    if (part.front() == '<') {
      xml += part;
      continue;
    }
    std::string path = part;
    if (path.rfind("file://", 0) == 0) path.erase(0, 7);
    xml += ReadFile(path, "Cyclone DDS configuration (CYCLONEDDS_URI)");
  }
  // Cyclone 0.10: <NetworkInterface name=".." | address=".."/>, or the older
  // <NetworkInterfaceAddress>..</NetworkInterfaceAddress>; "auto" or none at all picks a real one.
  static const std::regex element(R"(<NetworkInterface\b([^>]*)>)");
  static const std::regex attribute(R"re(\b(name|address)\s*=\s*"([^"]*)")re");
  static const std::regex old_style(R"(<NetworkInterfaceAddress>\s*([^<\s]*)\s*<)");
  int interfaces = 0;
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), element);
       it != std::sregex_iterator(); ++it) {
    const std::string attributes = (*it)[1];
    bool any = false;
    for (auto a = std::sregex_iterator(attributes.begin(), attributes.end(), attribute);
         a != std::sregex_iterator(); ++a) {
      if (!IsLoopbackName((*a)[2])) return false;
      any = true;
    }
    if (!any) return false;
    ++interfaces;
  }
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), old_style);
       it != std::sregex_iterator(); ++it) {
    if (!IsLoopbackName((*it)[1])) return false;
    ++interfaces;
  }
  return interfaces > 0;
}

std::optional<ParticipantSecurity> DaemonSecurity(const SecuritySettings& settings,
                                                  std::string_view program,
                                                  std::string_view cyclonedds_uri) {
  if (!settings.folder.empty()) return ParticipantSecurity::FromFolder(settings.folder);
  if (settings.allow_insecure || LoopbackOnlyProfile(cyclonedds_uri)) return std::nullopt;
  throw SecurityError(std::string(program) +
                      " refuses to run without DDS Security on the DDS profile CYCLONEDDS_URI='" +
                      std::string(cyclonedds_uri) +
                      "', which is not loopback-only: set dds.security to this participant's "
                      "folder (cranepick-pki enrol; docs/security.md), or dds.allow_insecure: "
                      "true to run open on purpose");
}

std::optional<ParticipantSecurity> DaemonSecurity(const SecuritySettings& settings,
                                                  std::string_view program) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  return DaemonSecurity(settings, program, uri != nullptr ? uri : "");
}

std::string SecurityLogLine(const std::optional<ParticipantSecurity>& security,
                            const SecuritySettings& settings) {
  if (security) return security->Describe();
  return settings.allow_insecure
             ? "warning: DDS Security off (dds.allow_insecure): anyone on this DDS network can "
               "join the domain"
             : "DDS Security off (a loopback-only DDS profile)";
}

}  // namespace cranepick::dds
