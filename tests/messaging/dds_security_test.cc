// The checks of an identity folder before Cyclone sees it, and the rule that keeps a daemon off
// an open network without DDS Security (messaging/dds_security.h). The processes that talk
// securely are in tests/security/dds_security_test.py.

#include "messaging/dds_security.h"

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "bench/pki_site.h"
#include "tests/test_support.h"

namespace cranepick::dds {
namespace {

using ::testing::HasSubstr;
using ::testing::MatchesRegex;

namespace fs = std::filesystem;

// One site with a valid participant "a" and another "b", made once by cranepick-pki.
class IdentityFolder : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new cranepick::testing::TempDir();
    const std::string site = (*dir_ / "site").string();
    ASSERT_NO_THROW(RunPki({{"init", site, "--site", "unit"},
                            {"enrol", site, "a", "graspd"},
                            {"enrol", site, "b", "operator"}},
                           *dir_ / "pki.log"));
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path Participant(const std::string& name) {
    return *dir_ / "site" / "participants" / name;
  }
  // A copy of participant `name` to spoil.
  fs::path Copy(const std::string& name) {
    fs::path copy = scratch_ / (name + "-" + std::to_string(copies_++));
    fs::copy(Participant(name), copy, fs::copy_options::recursive);
    return copy;
  }

  static cranepick::testing::TempDir* dir_;
  cranepick::testing::TempDir scratch_;
  int copies_ = 0;
};

cranepick::testing::TempDir* IdentityFolder::dir_ = nullptr;

TEST_F(IdentityFolder, AValidFolderIsReadAndDescribed) {
  const ParticipantSecurity s = ParticipantSecurity::FromFolder(Participant("a"));
  EXPECT_EQ(s.identity().subject, "O=unit,CN=a");
  EXPECT_GT(s.identity().not_after, std::chrono::system_clock::now());
  EXPECT_EQ(s.files().crl.filename(), "crl.pem");
  EXPECT_THAT(s.Describe(), HasSubstr("DDS Security on: identity O=unit,CN=a"));
}

TEST_F(IdentityFolder, PropertiesNameThePluginsAndFiles) {
  const ParticipantSecurity s = ParticipantSecurity::FromFolder(Participant("a"));
  dds_qos_t* qos = dds_create_qos();
  s.Apply(qos);
  char* value = nullptr;
  ASSERT_TRUE(dds_qget_prop(qos, "dds.sec.auth.identity_certificate", &value));
  EXPECT_EQ(std::string(value), "file:" + (Participant("a") / "identity.pem").string());
  dds_free(value);
  ASSERT_TRUE(dds_qget_prop(qos, "dds.sec.crypto.library.path", &value));
  EXPECT_EQ(fs::path(value), DefaultSecurityPluginDir() / "libdds_security_crypto.so");
  dds_free(value);
  ASSERT_TRUE(dds_qget_prop(qos, "org.eclipse.cyclonedds.sec.auth.crl", &value));
  dds_free(value);
  dds_delete_qos(qos);
}

TEST_F(IdentityFolder, EveryProblemIsNamed) {
  EXPECT_THROW(
      {
        try {
          ParticipantSecurity::FromFolder(scratch_ / "nowhere");
        } catch (const SecurityError& e) {
          EXPECT_THAT(e.what(), HasSubstr("nowhere: no such folder"));
          throw;
        }
      },
      SecurityError);
  const fs::path no_key = Copy("a");
  fs::remove(no_key / "identity.key");
  try {
    ParticipantSecurity::FromFolder(no_key);
    ADD_FAILURE() << "a folder without its key was accepted";
  } catch (const SecurityError& e) {
    EXPECT_THAT(e.what(),
                HasSubstr("private key " + (no_key / "identity.key").string() + ": no such file"));
  }
  const fs::path wrong_key = Copy("a");
  fs::copy_file(Participant("b") / "identity.key", wrong_key / "identity.key",
                fs::copy_options::overwrite_existing);
  try {
    ParticipantSecurity::FromFolder(wrong_key);
    ADD_FAILURE() << "b's key was accepted for a's certificate";
  } catch (const SecurityError& e) {
    EXPECT_THAT(e.what(), HasSubstr("is not the key of"));
  }
  const fs::path garbage = Copy("a");
  std::ofstream(garbage / "identity.pem") << "not a certificate\n";
  try {
    ParticipantSecurity::FromFolder(garbage);
    ADD_FAILURE() << "a garbage certificate was accepted";
  } catch (const SecurityError& e) {
    EXPECT_THAT(e.what(), HasSubstr("identity.pem: not a PEM certificate"));
  }
}

TEST_F(IdentityFolder, ValidityIsCheckedAtTheGivenTime) {
  const auto later = std::chrono::system_clock::now() + std::chrono::hours(24 * 400);
  try {
    ParticipantSecurity::FromFolder(Participant("a"), later);
    ADD_FAILURE() << "a certificate for 365 days was valid after 400";
  } catch (const SecurityError& e) {
    EXPECT_THAT(e.what(), MatchesRegex(".*\\(O=unit,CN=a, serial [0-9A-F]+\\) expired on "
                                       "[0-9]{4}-[0-9]{2}-[0-9]{2} [0-9:]{8} UTC.*"));
  }
  EXPECT_THROW(ParticipantSecurity::FromFolder(Participant("a"), later, scratch_.path()),
               SecurityError);  // no plugins there
}

TEST(LoopbackOnlyProfile, OnlyLoopbackInterfacesCount) {
  const std::string loopback =
      "file://" + cranepick::testing::RepoFile("deploy/cyclonedds/loopback.xml").string();
  const std::string lan =
      "file://" + cranepick::testing::RepoFile("deploy/cyclonedds/crane-lan.xml").string();
  EXPECT_TRUE(LoopbackOnlyProfile(loopback));
  EXPECT_FALSE(LoopbackOnlyProfile(lan));
  EXPECT_FALSE(LoopbackOnlyProfile(""));  // Cyclone picks a real interface
  EXPECT_FALSE(LoopbackOnlyProfile(loopback + "," + lan));
  EXPECT_TRUE(LoopbackOnlyProfile(
      "<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/>"
      "</Interfaces></General></Domain></CycloneDDS>"));
  EXPECT_FALSE(LoopbackOnlyProfile(
      "<CycloneDDS><Domain><General><Interfaces><NetworkInterface autodetermine=\"true\"/>"
      "</Interfaces></General></Domain></CycloneDDS>"));
  EXPECT_FALSE(LoopbackOnlyProfile(
      "<CycloneDDS><Domain><General><NetworkInterfaceAddress>eth0</NetworkInterfaceAddress>"
      "</General></Domain></CycloneDDS>"));
  EXPECT_THROW(LoopbackOnlyProfile("file:///nonexistent/cyclonedds.xml"), SecurityError);
}

TEST(DaemonSecurity, RefusesAnOpenNetworkUnlessToldSo) {
  const std::string lan =
      "file://" + cranepick::testing::RepoFile("deploy/cyclonedds/crane-lan.xml").string();
  try {
    DaemonSecurity({}, "graspd", lan);
    ADD_FAILURE() << "graspd ran open on the crane LAN";
  } catch (const SecurityError& e) {
    EXPECT_THAT(e.what(), HasSubstr("graspd refuses to run without DDS Security on the DDS "
                                    "profile CYCLONEDDS_URI='" +
                                    lan + "'"));
    EXPECT_THAT(e.what(), HasSubstr("dds.allow_insecure: true"));
  }
  EXPECT_FALSE(DaemonSecurity({.folder = {}, .allow_insecure = true}, "graspd", lan).has_value());
  EXPECT_FALSE(
      DaemonSecurity(
          {}, "graspd",
          "file://" + cranepick::testing::RepoFile("deploy/cyclonedds/loopback.xml").string())
          .has_value());
}

}  // namespace
}  // namespace cranepick::dds
