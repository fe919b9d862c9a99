#pragma once

/// @file
/// The `dds.security` and `dds.allow_insecure` keys that graspd's and crane-sequencer's configs
/// share (docs/security.md).

#include <filesystem>

#include "common/config.h"
#include "messaging/dds_security.h"

namespace cranepick::dds {

/// Reads `security` (the participant folder; relative paths from `base_dir`; "" or absent: none)
/// and `allow_insecure` (default false) of the config node `dds`. Throws ConfigError.
SecuritySettings ParseSecuritySettings(const ConfigNode& dds,
                                       const std::filesystem::path& base_dir);

}  // namespace cranepick::dds
