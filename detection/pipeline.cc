#include "detection/pipeline.h"

namespace cranepick::detection {

class Pipeline::Impl {
 public:
  std::string model_id;
};

Pipeline::Pipeline(const std::filesystem::path& model_dir, const PipelineSettings& /*settings*/)
    : impl_(std::make_unique<Impl>()) {
  throw ModelError(model_dir.string() + ": the detection pipeline is not implemented yet");
}

Pipeline::~Pipeline() = default;

DetectionResult Pipeline::Detect(const RgbdFrame& /*frame*/, const DetectOptions& /*options*/) {
  throw FrameError("the detection pipeline is not implemented yet");
}

const std::string& Pipeline::model_id() const { return impl_->model_id; }

}  // namespace cranepick::detection
