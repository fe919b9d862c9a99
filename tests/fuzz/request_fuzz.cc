// libFuzzer target: whatever a detection request carries, graspd's decoding (messaging::
// DecodeRequest) either returns a request or throws std::invalid_argument / camera::FrameError
// naming the field; it never crashes, reads outside the sample's buffers or throws anything else.
// Built in the sanitizer build (scripts/sanitize), which runs it for a bounded time on the
// corpus in tests/fuzz/corpus/request.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <fuzzer/FuzzedDataProvider.h>

#include "camera/frame_error.h"
#include "camera/rgbd_frame.h"
#include "messaging/messages.h"

namespace {

std::string Pick(FuzzedDataProvider& in, std::initializer_list<const char*> usual) {
  // Mostly the words graspd knows (so the fuzzer gets past them), sometimes anything.
  if (in.ConsumeBool()) return in.ConsumeRandomLengthString(24);
  const auto i = in.ConsumeIntegralInRange<std::size_t>(0, usual.size() - 1);
  return *(usual.begin() + static_cast<std::ptrdiff_t>(i));
}

double AnyDouble(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange<int>(0, 3)) {
    case 0:
      return in.ConsumeFloatingPoint<double>();  // NaN, inf and huge values included
    case 1:
      return in.ConsumeFloatingPointInRange<double>(-2.0, 2.0);
    default:
      return in.ConsumeFloatingPointInRange<double>(0.0, 1000.0);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  cranepick_srv_dds__DetectGrasps_Request_ sample{};
  sample.guid = in.ConsumeIntegral<std::uint64_t>();
  sample.seq = in.ConsumeIntegral<std::int64_t>();
  sample.use_inline_frame = in.ConsumeBool();
  sample.max_candidates = in.ConsumeIntegralInRange<std::uint32_t>(0, 2000);
  sample.roi = {in.ConsumeIntegral<std::uint32_t>(), in.ConsumeIntegral<std::uint32_t>(),
                in.ConsumeIntegral<std::uint32_t>(), in.ConsumeIntegral<std::uint32_t>()};
  sample.return_masks = in.ConsumeBool();
  // Only the enum's own values: a sample arrives typed (Cyclone's deserializer checks enums), and
  // loading any other value into the C enum is undefined behaviour before our code runs.
  sample.mask_encoding = static_cast<cranepick_srv_dds__MaskEncoding>(
      in.ConsumeIntegralInRange<int>(cranepick_srv_dds__MASK_NONE, cranepick_srv_dds__MASK_PNG));

  cranepick_msg_RgbdFrame& f = sample.frame;
  f.stamp_s = AnyDouble(in);
  std::string frame_id = in.ConsumeRandomLengthString(32);
  std::string colour_encoding = Pick(in, {"bgr8", "rgb8", "mono8"});
  std::string depth_encoding = Pick(in, {"32FC1", "16UC1"});
  f.frame_id = frame_id.data();
  f.colour_encoding = colour_encoding.data();
  f.depth_encoding = depth_encoding.data();
  f.intrinsics.fx = AnyDouble(in);
  f.intrinsics.fy = AnyDouble(in);
  f.intrinsics.cx = AnyDouble(in);
  f.intrinsics.cy = AnyDouble(in);
  // Small images (and sometimes a huge claimed size): the codec must check sizes against bytes.
  f.intrinsics.width = in.ConsumeBool() ? in.ConsumeIntegralInRange<std::uint32_t>(0, 64)
                                        : in.ConsumeIntegral<std::uint32_t>();
  f.intrinsics.height = in.ConsumeBool() ? in.ConsumeIntegralInRange<std::uint32_t>(0, 64)
                                         : in.ConsumeIntegral<std::uint32_t>();
  f.X_WC.translation.x = AnyDouble(in);
  f.X_WC.translation.y = AnyDouble(in);
  f.X_WC.translation.z = AnyDouble(in);
  for (double& r : f.X_WC.rotation_xyzw) r = AnyDouble(in);
  const std::size_t pixels = static_cast<std::size_t>(f.intrinsics.width % 65) *
                             static_cast<std::size_t>(f.intrinsics.height % 65);
  const auto colour_bytes =
      in.ConsumeBool() ? 3 * pixels : in.ConsumeIntegralInRange<std::size_t>(0, 4 * pixels + 8);
  const auto depth_bytes =
      in.ConsumeBool() ? 4 * pixels : in.ConsumeIntegralInRange<std::size_t>(0, 4 * pixels + 8);
  std::vector<std::uint8_t> colour = in.ConsumeBytes<std::uint8_t>(colour_bytes);
  std::vector<std::uint8_t> depth = in.ConsumeBytes<std::uint8_t>(depth_bytes);
  colour.resize(colour_bytes);
  depth.resize(depth_bytes);
  f.colour = {static_cast<std::uint32_t>(colour.size()), static_cast<std::uint32_t>(colour.size()),
              colour.data(), false};
  f.depth = {static_cast<std::uint32_t>(depth.size()), static_cast<std::uint32_t>(depth.size()),
             depth.data(), false};

  try {
    const cranepick::messaging::DetectRequest request = cranepick::messaging::DecodeRequest(sample);
    if (request.frame) {
      const cranepick::camera::RgbdFrame& frame = *request.frame;
      // What decoded is what graspd will run on: its images must be exactly the size it claims.
      if (frame.bgr.cols != static_cast<int>(frame.intrinsics.width) ||
          frame.bgr.rows != static_cast<int>(frame.intrinsics.height) ||
          frame.depth.size() != frame.bgr.size()) {
        std::abort();
      }
    }
  } catch (const std::invalid_argument&) {  // camera::FrameError is one
  }
  return 0;
}
