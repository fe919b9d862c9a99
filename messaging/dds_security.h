#pragma once

/// @file
/// DDS Security for one participant (docs/security.md): the folder that `cranepick-pki enrol`
/// makes for it, checked before Cyclone sees it, and turned into the participant QoS properties
/// of the OMG DDS Security plugins that Debian's Cyclone DDS ships (authentication with X.509
/// identities, access control with signed governance and permissions, AES-GCM crypto).
///
/// Cyclone refuses a bad identity too, but with a return code and a trace line that name neither
/// the file nor the reason; these checks do: a missing or unreadable file, a certificate that is
/// not yet valid or expired (with its dates), one the site's CRL revokes, or one that the site's
/// identity CA did not sign.

#include <chrono>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <dds/dds.h>

namespace cranepick::dds {

/// An identity or security file that cannot be used; what() names the file and the reason.
class SecurityError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The files of an enrolled participant, by their names in the folder cranepick-pki writes.
struct SecurityFiles {
  std::filesystem::path identity_ca;           ///< identity_ca.pem: the site's identity CA
  std::filesystem::path identity_certificate;  ///< identity.pem: this participant's certificate
  std::filesystem::path private_key;           ///< identity.key: its EC private key
  std::filesystem::path permissions_ca;        ///< permissions_ca.pem
  std::filesystem::path governance;            ///< governance.p7s, signed by the permissions CA
  std::filesystem::path permissions;           ///< permissions.p7s, signed by the permissions CA
  std::filesystem::path crl;  ///< crl.pem of the identity CA; empty when the folder has none
};

/// What the checks read off the identity certificate.
struct IdentityInfo {
  std::string subject;  ///< RFC 2253, e.g. "CN=graspd,O=crane site"
  std::string serial;   ///< hexadecimal
  std::chrono::system_clock::time_point not_before;
  std::chrono::system_clock::time_point not_after;
};

/// Where Debian's libddsc0debian keeps the security plugins (set by the build).
std::filesystem::path DefaultSecurityPluginDir();

/// DDS Security of one participant.
class ParticipantSecurity final {
 public:
  /// Reads and checks the participant folder `folder` at time `now`. Throws SecurityError
  /// naming the file and the problem (see the file comment).
  static ParticipantSecurity FromFolder(
      const std::filesystem::path& folder,
      std::chrono::system_clock::time_point now = std::chrono::system_clock::now(),
      const std::filesystem::path& plugin_dir = DefaultSecurityPluginDir());

  const SecurityFiles& files() const { return files_; }
  const IdentityInfo& identity() const { return identity_; }

  /// Sets the DDS Security properties (dds.sec.*) on a participant QoS.
  void Apply(dds_qos_t* qos) const;

  /// One line for a program's log: "DDS Security on: identity CN=…, valid until … UTC".
  std::string Describe() const;

 private:
  ParticipantSecurity() = default;

  SecurityFiles files_;
  IdentityInfo identity_;
  std::filesystem::path plugin_dir_;
};

/// The security keys of a daemon's config (`dds.security`, `dds.allow_insecure`).
struct SecuritySettings {
  std::filesystem::path folder;  ///< the participant's folder; empty: no DDS Security
  bool allow_insecure = false;   ///< run without security on a profile that is not loopback-only
};

/// True when every network interface that the Cyclone DDS configuration `cyclonedds_uri` (the
/// value of CYCLONEDDS_URI: comma-separated file:// URIs and inline XML) names is loopback (`lo`
/// or 127.x), so no DDS traffic can leave the machine. An unset or empty value is not loopback
/// (Cyclone then picks the first multicast-capable interface). A file that cannot be read throws
/// SecurityError.
bool LoopbackOnlyProfile(std::string_view cyclonedds_uri);

/// The DDS Security of daemon `program`: the checked folder of `settings` when it names one;
/// std::nullopt when it names none and either `allow_insecure` is set or the profile
/// `cyclonedds_uri` is loopback-only (development and tests). Otherwise throws SecurityError:
/// "<program> refuses to run without DDS Security on the DDS profile …".
std::optional<ParticipantSecurity> DaemonSecurity(const SecuritySettings& settings,
                                                  std::string_view program,
                                                  std::string_view cyclonedds_uri);
/// DaemonSecurity on this process's CYCLONEDDS_URI.
std::optional<ParticipantSecurity> DaemonSecurity(const SecuritySettings& settings,
                                                  std::string_view program);

/// The log line that says what a program joins DDS with: `security`'s Describe(), or that
/// security is off, and why (`settings`).
std::string SecurityLogLine(const std::optional<ParticipantSecurity>& security,
                            const SecuritySettings& settings);

/// "YYYY-mm-dd HH:MM:SS UTC".
std::string FormatUtc(std::chrono::system_clock::time_point t);

}  // namespace cranepick::dds
