#pragma once

/// @file
/// Modbus/TCP codec: MBAP framing and the PDUs of function codes 3, 4, 16 and 23 with their
/// exception responses. No I/O and no dependencies beyond the standard library, so the same
/// code serves the client, the emulator and the fuzz target.
///
/// Sizes follow the Modbus Application Protocol v1.1b3: an ADU is a 7-byte MBAP header (transaction
/// id, protocol id 0, length = unit id + PDU bytes, unit id) followed by a PDU of at most 253
/// bytes. All 16-bit fields are big-endian.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

namespace cranepick::plc::modbus {

inline constexpr std::size_t kMbapSize = 7;
inline constexpr std::size_t kMaxPduSize = 253;
inline constexpr std::size_t kMaxAduSize = kMbapSize + kMaxPduSize;  // 260
/// Register-count limits of the specification.
inline constexpr std::uint16_t kMaxReadCount = 125;            // fc 3, 4, and the read part of 23
inline constexpr std::uint16_t kMaxWriteCount = 123;           // fc 16
inline constexpr std::uint16_t kMaxReadWriteWriteCount = 121;  // the write part of fc 23

enum class FunctionCode : std::uint8_t {
  kReadHoldingRegisters = 3,
  kReadInputRegisters = 4,
  kWriteMultipleRegisters = 16,
  kReadWriteMultipleRegisters = 23,
};

enum class ExceptionCode : std::uint8_t {
  kIllegalFunction = 1,
  kIllegalDataAddress = 2,
  kIllegalDataValue = 3,
  kServerDeviceFailure = 4,
  kServerDeviceBusy = 6,  ///< another connection holds the write lease (plc/REGISTERS.md)
};
std::string ExceptionName(ExceptionCode code);

struct MbapHeader {
  std::uint16_t transaction_id = 0;
  std::uint16_t protocol_id = 0;
  std::uint16_t length = 0;  ///< bytes that follow the length field: unit id + PDU
  std::uint8_t unit_id = 0;
};

/// fc 3 or 4.
struct ReadRequest {
  FunctionCode function = FunctionCode::kReadHoldingRegisters;
  std::uint16_t address = 0;
  std::uint16_t count = 0;
};
/// fc 16.
struct WriteRequest {
  std::uint16_t address = 0;
  std::vector<std::uint16_t> values;
};
/// fc 23: the write happens before the read.
struct ReadWriteRequest {
  std::uint16_t read_address = 0;
  std::uint16_t read_count = 0;
  std::uint16_t write_address = 0;
  std::vector<std::uint16_t> values;
};
using RequestPdu = std::variant<ReadRequest, WriteRequest, ReadWriteRequest>;

struct Request {
  MbapHeader header;
  RequestPdu pdu;
};

/// Registers read (fc 3, 4, 23).
struct ReadResponse {
  FunctionCode function = FunctionCode::kReadHoldingRegisters;
  std::vector<std::uint16_t> values;
};
/// Echo of a write (fc 16).
struct WriteResponse {
  std::uint16_t address = 0;
  std::uint16_t count = 0;
};
struct ExceptionResponse {
  FunctionCode function = FunctionCode::kReadHoldingRegisters;  ///< without the 0x80 bit
  ExceptionCode code = ExceptionCode::kIllegalFunction;
};
using ResponsePdu = std::variant<ReadResponse, WriteResponse, ExceptionResponse>;

struct Response {
  MbapHeader header;
  ResponsePdu pdu;
};

/// A frame that cannot be understood at all: the connection should be dropped. Distinct from a
/// well-framed request the server must answer with an exception.
struct FramingError {
  std::string reason;
};

/// What a server gets from decoding one ADU: a request to serve, an exception to answer (the
/// request was framed correctly but is malformed or unsupported), or a framing error.
struct ExceptionReply {
  MbapHeader header;
  ExceptionResponse exception;
};
using DecodedRequest = std::variant<Request, ExceptionReply, FramingError>;

/// Decodes one complete ADU (as FrameSplitter delivers it) on the server side.
DecodedRequest DecodeRequest(std::span<const std::uint8_t> adu);

/// Decodes one complete ADU on the client side and checks it answers `request`: same transaction
/// and unit id, same function, and the register count or echo the request asked for.
std::variant<Response, FramingError> DecodeResponse(std::span<const std::uint8_t> adu,
                                                    const Request& request);

/// Encoders append one ADU to `out` and return its size. The header's length field is computed;
/// its other fields are taken from `header`. Throw std::invalid_argument for counts outside the
/// specification's limits.
std::size_t EncodeRequest(const MbapHeader& header, const RequestPdu& pdu,
                          std::vector<std::uint8_t>& out);
std::size_t EncodeResponse(const MbapHeader& header, const ResponsePdu& pdu,
                           std::vector<std::uint8_t>& out);

/// Splits a TCP byte stream into ADUs by the MBAP length field.
class FrameSplitter {
 public:
  /// Appends received bytes.
  void Append(std::span<const std::uint8_t> bytes);
  /// The next complete ADU, if one has arrived; a FramingError when the stream cannot be a
  /// Modbus/TCP stream (protocol id not 0, length outside 2..254): the caller must close.
  std::optional<std::variant<std::vector<std::uint8_t>, FramingError>> Next();
  std::size_t buffered() const { return buffer_.size() - start_; }

 private:
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
};

/// Reads the MBAP header at the start of `bytes` (at least kMbapSize bytes).
MbapHeader ReadMbap(std::span<const std::uint8_t> bytes);

}  // namespace cranepick::plc::modbus
