// libFuzzer target: whatever bytes arrive, the Modbus decoders and the frame splitter must
// neither crash nor read out of bounds, and what they accept must re-encode to the same bytes.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <variant>
#include <vector>

#include "plc/modbus.h"

namespace modbus = cranepick::plc::modbus;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);

  const modbus::DecodedRequest decoded = modbus::DecodeRequest(bytes);
  if (const auto* request = std::get_if<modbus::Request>(&decoded)) {
    std::vector<std::uint8_t> again;
    modbus::EncodeRequest(request->header, request->pdu, again);
    if (again.size() != size || !std::equal(again.begin(), again.end(), bytes.begin())) {
      std::abort();  // an accepted request must be exactly what was on the wire
    }
    // Whatever a server answers must decode on the client side.
    std::vector<std::uint8_t> answer;
    modbus::EncodeResponse(request->header,
                           modbus::ExceptionResponse{modbus::FunctionCode::kReadHoldingRegisters,
                                                     modbus::ExceptionCode::kServerDeviceFailure},
                           answer);
    (void)modbus::DecodeResponse(answer, *request);
    (void)modbus::DecodeResponse(bytes, *request);
  }

  modbus::FrameSplitter splitter;
  // Feed in two pieces to exercise reassembly.
  const std::size_t half = size / 2;
  splitter.Append(bytes.first(half));
  splitter.Append(bytes.subspan(half));
  for (int i = 0; i < 64; ++i) {
    auto next = splitter.Next();
    if (!next || std::holds_alternative<modbus::FramingError>(*next)) break;
    (void)modbus::DecodeRequest(std::get<std::vector<std::uint8_t>>(*next));
  }
  return 0;
}
