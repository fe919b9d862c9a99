// libFuzzer target: whatever a model directory's manifest.json holds, the runtime's parser
// (detection::ParseManifest) either returns a manifest or throws ModelError naming the source,
// the key and the problem; it never crashes, hangs, or lets nlohmann's exceptions (type_error,
// out_of_range) or another escape. graspd refuses to start on a bad manifest with that message.
// Built in the sanitizer build (scripts/sanitize), which runs it for a bounded time on the corpus
// in tests/fuzz/corpus/manifest (the shipped model's manifest and edits of it).

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "detection/errors.h"
#include "detection/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)cranepick::detection::ParseManifest(text, "fuzz/manifest.json");
  } catch (const cranepick::detection::ModelError& e) {
    // A refusal must say where: the message starts with the source's name.
    if (std::string(e.what()).rfind("fuzz/manifest.json", 0) != 0) std::abort();
  }
  return 0;
}
