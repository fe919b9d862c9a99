#include "plc/modbus.h"

#include <stdexcept>
#include <utility>

namespace cranepick::plc::modbus {

namespace {

constexpr std::uint8_t kExceptionBit = 0x80;
// The MBAP length field counts the unit id and the PDU: 2 (unit id + function) to 254.
constexpr std::uint16_t kMinLengthField = 2;
constexpr std::uint16_t kMaxLengthField = 1 + kMaxPduSize;

std::uint16_t Be16(std::span<const std::uint8_t> bytes, std::size_t at) {
  return static_cast<std::uint16_t>((bytes[at] << 8) | bytes[at + 1]);
}

void PutBe16(std::vector<std::uint8_t>& out, std::uint16_t value) {
  out.push_back(static_cast<std::uint8_t>(value >> 8));
  out.push_back(static_cast<std::uint8_t>(value & 0xff));
}

std::vector<std::uint16_t> ReadValues(std::span<const std::uint8_t> bytes, std::size_t at,
                                      std::size_t count) {
  std::vector<std::uint16_t> values(count);
  for (std::size_t i = 0; i < count; ++i) values[i] = Be16(bytes, at + 2 * i);
  return values;
}

bool IsSupported(std::uint8_t function) {
  return function == 3 || function == 4 || function == 16 || function == 23;
}

/// Checks what every ADU must satisfy; on success `header` holds its MBAP header.
std::optional<FramingError> CheckFraming(std::span<const std::uint8_t> adu, MbapHeader& header) {
  if (adu.size() < kMbapSize + 1) {
    return FramingError{"truncated frame: " + std::to_string(adu.size()) +
                        " bytes, a Modbus/TCP frame has at least 8"};
  }
  if (adu.size() > kMaxAduSize) {
    return FramingError{"oversized frame: " + std::to_string(adu.size()) +
                        " bytes, at most 260 allowed"};
  }
  header = ReadMbap(adu);
  if (header.protocol_id != 0) {
    return FramingError{"protocol id " + std::to_string(header.protocol_id) + " is not Modbus (0)"};
  }
  if (header.length != adu.size() - 6) {
    return FramingError{"MBAP length " + std::to_string(header.length) + " does not match the " +
                        std::to_string(adu.size() - 6) + " bytes that follow it"};
  }
  return std::nullopt;
}

ExceptionReply Reject(const MbapHeader& header, std::uint8_t function, ExceptionCode code) {
  return ExceptionReply{header, ExceptionResponse{static_cast<FunctionCode>(function), code}};
}

/// A block of `count` registers from `address` must not run past the 16-bit address space.
bool FitsAddressSpace(std::uint16_t address, std::uint16_t count) {
  return static_cast<std::uint32_t>(address) + count <= 0x10000u;
}

}  // namespace

std::string ExceptionName(ExceptionCode code) {
  switch (code) {
    case ExceptionCode::kIllegalFunction:
      return "illegal function (1)";
    case ExceptionCode::kIllegalDataAddress:
      return "illegal data address (2)";
    case ExceptionCode::kIllegalDataValue:
      return "illegal data value (3)";
    case ExceptionCode::kServerDeviceFailure:
      return "server device failure (4)";
    case ExceptionCode::kServerDeviceBusy:
      return "server device busy (6)";
  }
  return "exception " + std::to_string(static_cast<int>(code));
}

MbapHeader ReadMbap(std::span<const std::uint8_t> bytes) {
  MbapHeader header;
  header.transaction_id = Be16(bytes, 0);
  header.protocol_id = Be16(bytes, 2);
  header.length = Be16(bytes, 4);
  header.unit_id = bytes[6];
  return header;
}

DecodedRequest DecodeRequest(std::span<const std::uint8_t> adu) {
  MbapHeader header;
  if (auto error = CheckFraming(adu, header)) return *error;
  const std::span<const std::uint8_t> pdu = adu.subspan(kMbapSize);
  const std::uint8_t function = pdu[0];
  if (!IsSupported(function)) {
    return Reject(header, function, ExceptionCode::kIllegalFunction);
  }
  const auto bad_value = [&] { return Reject(header, function, ExceptionCode::kIllegalDataValue); };
  const auto bad_address = [&] {
    return Reject(header, function, ExceptionCode::kIllegalDataAddress);
  };

  if (function == 3 || function == 4) {
    if (pdu.size() != 5) return bad_value();
    ReadRequest read{static_cast<FunctionCode>(function), Be16(pdu, 1), Be16(pdu, 3)};
    if (read.count < 1 || read.count > kMaxReadCount) return bad_value();
    if (!FitsAddressSpace(read.address, read.count)) return bad_address();
    return Request{header, read};
  }
  if (function == 16) {
    if (pdu.size() < 6) return bad_value();
    const std::uint16_t address = Be16(pdu, 1);
    const std::uint16_t count = Be16(pdu, 3);
    const std::uint8_t byte_count = pdu[5];
    if (count < 1 || count > kMaxWriteCount || byte_count != 2 * count ||
        pdu.size() != 6u + byte_count) {
      return bad_value();
    }
    if (!FitsAddressSpace(address, count)) return bad_address();
    return Request{header, WriteRequest{address, ReadValues(pdu, 6, count)}};
  }
  // function 23
  if (pdu.size() < 10) return bad_value();
  ReadWriteRequest rw;
  rw.read_address = Be16(pdu, 1);
  rw.read_count = Be16(pdu, 3);
  rw.write_address = Be16(pdu, 5);
  const std::uint16_t write_count = Be16(pdu, 7);
  const std::uint8_t byte_count = pdu[9];
  if (rw.read_count < 1 || rw.read_count > kMaxReadCount || write_count < 1 ||
      write_count > kMaxReadWriteWriteCount || byte_count != 2 * write_count ||
      pdu.size() != 10u + byte_count) {
    return bad_value();
  }
  if (!FitsAddressSpace(rw.read_address, rw.read_count) ||
      !FitsAddressSpace(rw.write_address, write_count)) {
    return bad_address();
  }
  rw.values = ReadValues(pdu, 10, write_count);
  return Request{header, std::move(rw)};
}

std::variant<Response, FramingError> DecodeResponse(std::span<const std::uint8_t> adu,
                                                    const Request& request) {
  MbapHeader header;
  if (auto error = CheckFraming(adu, header)) return *error;
  if (header.transaction_id != request.header.transaction_id) {
    return FramingError{"response transaction id " + std::to_string(header.transaction_id) +
                        " does not answer request " +
                        std::to_string(request.header.transaction_id)};
  }
  if (header.unit_id != request.header.unit_id) {
    return FramingError{"response unit id " + std::to_string(header.unit_id) +
                        " does not match the request's " + std::to_string(request.header.unit_id)};
  }
  const std::span<const std::uint8_t> pdu = adu.subspan(kMbapSize);
  const FunctionCode expected = std::visit(
      [](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, ReadRequest>) {
          return r.function;
        } else if constexpr (std::is_same_v<T, WriteRequest>) {
          return FunctionCode::kWriteMultipleRegisters;
        } else {
          return FunctionCode::kReadWriteMultipleRegisters;
        }
      },
      request.pdu);
  const auto expected_byte = static_cast<std::uint8_t>(expected);
  if (pdu[0] == (expected_byte | kExceptionBit)) {
    if (pdu.size() != 2) return FramingError{"exception response must be 2 PDU bytes"};
    return Response{header, ExceptionResponse{expected, static_cast<ExceptionCode>(pdu[1])}};
  }
  if (pdu[0] != expected_byte) {
    return FramingError{"response function " + std::to_string(pdu[0]) + " does not answer " +
                        std::to_string(expected_byte)};
  }
  if (const auto* write = std::get_if<WriteRequest>(&request.pdu)) {
    if (pdu.size() != 5) return FramingError{"write response must be 5 PDU bytes"};
    const WriteResponse echo{Be16(pdu, 1), Be16(pdu, 3)};
    if (echo.address != write->address || echo.count != write->values.size()) {
      return FramingError{"write response does not echo the request's address and count"};
    }
    return Response{header, echo};
  }
  const std::uint16_t count = std::holds_alternative<ReadRequest>(request.pdu)
                                  ? std::get<ReadRequest>(request.pdu).count
                                  : std::get<ReadWriteRequest>(request.pdu).read_count;
  if (pdu.size() < 2 || pdu[1] != 2 * count || pdu.size() != 2u + pdu[1]) {
    return FramingError{"read response carries " +
                        std::to_string(pdu.size() >= 2 ? pdu[1] / 2 : 0) +
                        " registers, the request asked for " + std::to_string(count)};
  }
  return Response{header, ReadResponse{expected, ReadValues(pdu, 2, count)}};
}

namespace {

std::size_t FinishAdu(std::vector<std::uint8_t>& out, std::size_t start) {
  const std::size_t length = out.size() - start - 6;
  out[start + 4] = static_cast<std::uint8_t>(length >> 8);
  out[start + 5] = static_cast<std::uint8_t>(length & 0xff);
  return out.size() - start;
}

void BeginAdu(const MbapHeader& header, std::vector<std::uint8_t>& out) {
  PutBe16(out, header.transaction_id);
  PutBe16(out, 0);
  PutBe16(out, 0);  // length, filled in by FinishAdu
  out.push_back(header.unit_id);
}

void CheckCount(std::size_t count, std::size_t max, const char* what) {
  if (count < 1 || count > max) {
    throw std::invalid_argument(std::string(what) + " register count " + std::to_string(count) +
                                " is outside 1.." + std::to_string(max));
  }
}

}  // namespace

std::size_t EncodeRequest(const MbapHeader& header, const RequestPdu& pdu,
                          std::vector<std::uint8_t>& out) {
  const std::size_t start = out.size();
  BeginAdu(header, out);
  std::visit(
      [&out](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, ReadRequest>) {
          CheckCount(r.count, kMaxReadCount, "read");
          out.push_back(static_cast<std::uint8_t>(r.function));
          PutBe16(out, r.address);
          PutBe16(out, r.count);
        } else if constexpr (std::is_same_v<T, WriteRequest>) {
          CheckCount(r.values.size(), kMaxWriteCount, "write");
          out.push_back(static_cast<std::uint8_t>(FunctionCode::kWriteMultipleRegisters));
          PutBe16(out, r.address);
          PutBe16(out, static_cast<std::uint16_t>(r.values.size()));
          out.push_back(static_cast<std::uint8_t>(2 * r.values.size()));
          for (const std::uint16_t v : r.values) PutBe16(out, v);
        } else {
          CheckCount(r.read_count, kMaxReadCount, "read/write read");
          CheckCount(r.values.size(), kMaxReadWriteWriteCount, "read/write write");
          out.push_back(static_cast<std::uint8_t>(FunctionCode::kReadWriteMultipleRegisters));
          PutBe16(out, r.read_address);
          PutBe16(out, r.read_count);
          PutBe16(out, r.write_address);
          PutBe16(out, static_cast<std::uint16_t>(r.values.size()));
          out.push_back(static_cast<std::uint8_t>(2 * r.values.size()));
          for (const std::uint16_t v : r.values) PutBe16(out, v);
        }
      },
      pdu);
  return FinishAdu(out, start);
}

std::size_t EncodeResponse(const MbapHeader& header, const ResponsePdu& pdu,
                           std::vector<std::uint8_t>& out) {
  const std::size_t start = out.size();
  BeginAdu(header, out);
  std::visit(
      [&out](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, ReadResponse>) {
          CheckCount(r.values.size(), kMaxReadCount, "read response");
          out.push_back(static_cast<std::uint8_t>(r.function));
          out.push_back(static_cast<std::uint8_t>(2 * r.values.size()));
          for (const std::uint16_t v : r.values) PutBe16(out, v);
        } else if constexpr (std::is_same_v<T, WriteResponse>) {
          out.push_back(static_cast<std::uint8_t>(FunctionCode::kWriteMultipleRegisters));
          PutBe16(out, r.address);
          PutBe16(out, r.count);
        } else {
          out.push_back(
              static_cast<std::uint8_t>(static_cast<std::uint8_t>(r.function) | kExceptionBit));
          out.push_back(static_cast<std::uint8_t>(r.code));
        }
      },
      pdu);
  return FinishAdu(out, start);
}

void FrameSplitter::Append(std::span<const std::uint8_t> bytes) {
  if (start_ > 0 && start_ >= buffer_.size() / 2) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

std::optional<std::variant<std::vector<std::uint8_t>, FramingError>> FrameSplitter::Next() {
  if (buffered() < kMbapSize) return std::nullopt;
  const std::span<const std::uint8_t> pending(buffer_.data() + start_, buffered());
  const MbapHeader header = ReadMbap(pending);
  if (header.protocol_id != 0) {
    return FramingError{"protocol id " + std::to_string(header.protocol_id) + " is not Modbus (0)"};
  }
  if (header.length < kMinLengthField || header.length > kMaxLengthField) {
    return FramingError{"MBAP length " + std::to_string(header.length) + " is outside 2..254"};
  }
  const std::size_t size = 6u + header.length;
  if (pending.size() < size) return std::nullopt;
  std::vector<std::uint8_t> adu(pending.begin(),
                                pending.begin() + static_cast<std::ptrdiff_t>(size));
  start_ += size;
  return adu;
}

}  // namespace cranepick::plc::modbus
