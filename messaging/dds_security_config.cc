#include "messaging/dds_security_config.h"

namespace cranepick::dds {

SecuritySettings ParseSecuritySettings(const ConfigNode& dds,
                                       const std::filesystem::path& base_dir) {
  SecuritySettings settings;
  if (dds.Has("security")) {
    const std::filesystem::path folder = dds.String("security");
    if (!folder.empty())
      settings.folder = std::filesystem::absolute(base_dir / folder).lexically_normal();
  }
  if (dds.Has("allow_insecure")) settings.allow_insecure = dds.Boolean("allow_insecure");
  return settings;
}

}  // namespace cranepick::dds
