#include "plc/modbus.h"

#include <stdexcept>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace cranepick::plc::modbus {
namespace {

using ::testing::ElementsAre;
using ::testing::ElementsAreArray;
using ::testing::HasSubstr;
using Bytes = std::vector<std::uint8_t>;

MbapHeader Header(std::uint16_t transaction = 7, std::uint8_t unit = 1) {
  return MbapHeader{transaction, 0, 0, unit};
}

Bytes Encode(const RequestPdu& pdu, std::uint16_t transaction = 7) {
  Bytes out;
  EncodeRequest(Header(transaction), pdu, out);
  return out;
}

/// The exception a server must answer to `adu`.
ExceptionCode ExceptionFor(const Bytes& adu) {
  const DecodedRequest decoded = DecodeRequest(adu);
  const auto* reply = std::get_if<ExceptionReply>(&decoded);
  if (reply == nullptr) {
    ADD_FAILURE() << "expected an exception reply";
    return ExceptionCode::kServerDeviceFailure;
  }
  return reply->exception.code;
}

std::string FramingErrorOf(const Bytes& adu) {
  const DecodedRequest decoded = DecodeRequest(adu);
  const auto* error = std::get_if<FramingError>(&decoded);
  return error == nullptr ? "(no framing error)" : error->reason;
}

TEST(ModbusCodec, EncodesReadHoldingRegistersByTheSpecification) {
  // Modbus Application Protocol v1.1b3, §6.3: read 3 registers from 0x006B.
  const Bytes adu = Encode(ReadRequest{FunctionCode::kReadHoldingRegisters, 0x006B, 3}, 0x1234);
  EXPECT_THAT(adu,
              ElementsAre(0x12, 0x34, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 0x6B, 0x00, 0x03));
}

TEST(ModbusCodec, RequestsRoundTrip) {
  const std::vector<RequestPdu> pdus = {
      ReadRequest{FunctionCode::kReadHoldingRegisters, 100, 56},
      ReadRequest{FunctionCode::kReadInputRegisters, 0, 125},
      WriteRequest{2, {1, 2, 3, 0xffff}},
      ReadWriteRequest{100, 56, 0, std::vector<std::uint16_t>(14, 0xabcd)},
  };
  for (const RequestPdu& pdu : pdus) {
    const Bytes adu = Encode(pdu);
    const DecodedRequest decoded = DecodeRequest(adu);
    ASSERT_TRUE(std::holds_alternative<Request>(decoded));
    const Request& request = std::get<Request>(decoded);
    EXPECT_EQ(request.header.transaction_id, 7);
    EXPECT_EQ(request.header.length, adu.size() - 6);
    EXPECT_EQ(Encode(request.pdu), adu);
  }
}

TEST(ModbusCodec, ReadWriteRequestLayout) {
  // §6.17: read 6 from 0x0003, write 3 to 0x000E.
  const Bytes adu = Encode(ReadWriteRequest{0x0003, 6, 0x000E, {0x00FF, 0x00FF, 0x00FF}});
  EXPECT_THAT(Bytes(adu.begin() + 7, adu.end()),
              ElementsAre(0x17, 0x00, 0x03, 0x00, 0x06, 0x00, 0x0E, 0x00, 0x03, 0x06, 0x00, 0xFF,
                          0x00, 0xFF, 0x00, 0xFF));
}

TEST(ModbusCodec, UnknownFunctionIsIllegalFunction) {
  Bytes adu = Encode(ReadRequest{FunctionCode::kReadHoldingRegisters, 0, 1});
  adu[7] = 5;  // write single coil: not served
  EXPECT_EQ(ExceptionFor(adu), ExceptionCode::kIllegalFunction);
  adu[7] = 0x83;  // an exception code is no request
  EXPECT_EQ(ExceptionFor(adu), ExceptionCode::kIllegalFunction);
}

TEST(ModbusCodec, BadCountsAndLengthsAreIllegalDataValue) {
  // Count 0 and 126 for a read.
  Bytes read = Encode(ReadRequest{FunctionCode::kReadInputRegisters, 0, 1});
  read[11] = 0;
  EXPECT_EQ(ExceptionFor(read), ExceptionCode::kIllegalDataValue);
  read[11] = 126;
  EXPECT_EQ(ExceptionFor(read), ExceptionCode::kIllegalDataValue);
  // A read PDU with a trailing byte (length field kept consistent).
  Bytes long_read = Encode(ReadRequest{FunctionCode::kReadInputRegisters, 0, 1});
  long_read.push_back(0);
  long_read[5] = static_cast<std::uint8_t>(long_read.size() - 6);
  EXPECT_EQ(ExceptionFor(long_read), ExceptionCode::kIllegalDataValue);
  // A write whose byte count disagrees with its register count.
  Bytes write = Encode(WriteRequest{0, {1, 2}});
  write[12] = 5;
  EXPECT_EQ(ExceptionFor(write), ExceptionCode::kIllegalDataValue);
  // A read/write asking to write 122 registers (limit 121).
  Bytes rw = Encode(ReadWriteRequest{0, 1, 0, {1}});
  rw[15] = 122;
  EXPECT_EQ(ExceptionFor(rw), ExceptionCode::kIllegalDataValue);
  // A read/write cut short inside its PDU.
  Bytes short_rw = Encode(ReadWriteRequest{0, 1, 0, {1, 2}});
  short_rw.resize(short_rw.size() - 2);
  short_rw[5] = static_cast<std::uint8_t>(short_rw.size() - 6);
  EXPECT_EQ(ExceptionFor(short_rw), ExceptionCode::kIllegalDataValue);
}

TEST(ModbusCodec, BlocksPastTheAddressSpaceAreIllegalDataAddress) {
  EXPECT_EQ(ExceptionFor(Encode(ReadRequest{FunctionCode::kReadHoldingRegisters, 0xFFF0, 20})),
            ExceptionCode::kIllegalDataAddress);
  EXPECT_EQ(ExceptionFor(Encode(WriteRequest{0xFFFF, {1, 2}})), ExceptionCode::kIllegalDataAddress);
  EXPECT_EQ(ExceptionFor(Encode(ReadWriteRequest{0, 1, 0xFFFF, {1, 2}})),
            ExceptionCode::kIllegalDataAddress);
}

TEST(ModbusCodec, MalformedFramesAreFramingErrors) {
  const Bytes good = Encode(ReadRequest{FunctionCode::kReadHoldingRegisters, 0, 1});
  EXPECT_THAT(FramingErrorOf(Bytes(good.begin(), good.begin() + 7)), HasSubstr("truncated"));
  EXPECT_THAT(FramingErrorOf(Bytes{}), HasSubstr("truncated"));
  EXPECT_THAT(FramingErrorOf(Bytes(300, 0)), HasSubstr("oversized"));
  Bytes protocol = good;
  protocol[3] = 1;
  EXPECT_THAT(FramingErrorOf(protocol), HasSubstr("protocol id 1"));
  Bytes length = good;
  length[5] = 9;
  EXPECT_THAT(FramingErrorOf(length), HasSubstr("MBAP length 9"));
  // Random garbage never decodes as a request.
  const Bytes garbage = {0xde, 0xad, 0xbe, 0xef, 0x00, 0x11, 0x22, 0x33, 0x44};
  EXPECT_FALSE(std::holds_alternative<Request>(DecodeRequest(garbage)));
}

TEST(ModbusCodec, EveryExceptionResponseEncodesAndDecodes) {
  const Request request{Header(9), ReadRequest{FunctionCode::kReadInputRegisters, 0, 4}};
  for (const ExceptionCode code :
       {ExceptionCode::kIllegalFunction, ExceptionCode::kIllegalDataAddress,
        ExceptionCode::kIllegalDataValue, ExceptionCode::kServerDeviceFailure,
        ExceptionCode::kServerDeviceBusy}) {
    Bytes adu;
    EncodeResponse(Header(9), ExceptionResponse{FunctionCode::kReadInputRegisters, code}, adu);
    EXPECT_THAT(Bytes(adu.begin() + 7, adu.end()),
                ElementsAre(0x84, static_cast<std::uint8_t>(code)));
    const auto decoded = DecodeResponse(adu, request);
    ASSERT_TRUE(std::holds_alternative<Response>(decoded)) << ExceptionName(code);
    const auto& pdu = std::get<Response>(decoded).pdu;
    ASSERT_TRUE(std::holds_alternative<ExceptionResponse>(pdu));
    EXPECT_EQ(std::get<ExceptionResponse>(pdu).code, code);
  }
  EXPECT_EQ(ExceptionName(ExceptionCode::kIllegalDataValue), "illegal data value (3)");
}

TEST(ModbusCodec, ResponsesMustAnswerTheirRequest) {
  const Request read{Header(5), ReadRequest{FunctionCode::kReadHoldingRegisters, 10, 2}};
  Bytes ok;
  EncodeResponse(Header(5), ReadResponse{FunctionCode::kReadHoldingRegisters, {0x1111, 0x2222}},
                 ok);
  const auto decoded = DecodeResponse(ok, read);
  ASSERT_TRUE(std::holds_alternative<Response>(decoded));
  EXPECT_THAT(std::get<ReadResponse>(std::get<Response>(decoded).pdu).values,
              ElementsAre(0x1111, 0x2222));

  Bytes other_transaction;
  EncodeResponse(Header(6), ReadResponse{FunctionCode::kReadHoldingRegisters, {1, 2}},
                 other_transaction);
  EXPECT_THAT(std::get<FramingError>(DecodeResponse(other_transaction, read)).reason,
              HasSubstr("transaction id 6"));
  Bytes other_unit;
  EncodeResponse(Header(5, 2), ReadResponse{FunctionCode::kReadHoldingRegisters, {1, 2}},
                 other_unit);
  EXPECT_THAT(std::get<FramingError>(DecodeResponse(other_unit, read)).reason,
              HasSubstr("unit id 2"));
  Bytes too_few;
  EncodeResponse(Header(5), ReadResponse{FunctionCode::kReadHoldingRegisters, {1}}, too_few);
  EXPECT_THAT(std::get<FramingError>(DecodeResponse(too_few, read)).reason,
              HasSubstr("asked for 2"));
  Bytes wrong_function;
  EncodeResponse(Header(5), ReadResponse{FunctionCode::kReadInputRegisters, {1, 2}},
                 wrong_function);
  EXPECT_THAT(std::get<FramingError>(DecodeResponse(wrong_function, read)).reason,
              HasSubstr("does not answer"));

  const Request write{Header(8), WriteRequest{3, {1, 2, 3}}};
  Bytes echo;
  EncodeResponse(Header(8), WriteResponse{3, 3}, echo);
  EXPECT_TRUE(std::holds_alternative<Response>(DecodeResponse(echo, write)));
  Bytes bad_echo;
  EncodeResponse(Header(8), WriteResponse{4, 3}, bad_echo);
  EXPECT_TRUE(std::holds_alternative<FramingError>(DecodeResponse(bad_echo, write)));
}

TEST(ModbusCodec, EncoderRefusesCountsOutsideTheSpecification) {
  Bytes out;
  EXPECT_THROW(
      EncodeRequest(Header(), ReadRequest{FunctionCode::kReadHoldingRegisters, 0, 126}, out),
      std::invalid_argument);
  EXPECT_THROW(EncodeRequest(Header(), WriteRequest{0, std::vector<std::uint16_t>(124)}, out),
               std::invalid_argument);
  EXPECT_THROW(EncodeRequest(Header(), WriteRequest{0, {}}, out), std::invalid_argument);
  EXPECT_THROW(
      EncodeRequest(Header(), ReadWriteRequest{0, 1, 0, std::vector<std::uint16_t>(122)}, out),
      std::invalid_argument);
}

TEST(FrameSplitter, ReassemblesFramesAcrossChunksAndSplitsBackToBack) {
  const Bytes a = Encode(ReadRequest{FunctionCode::kReadHoldingRegisters, 0, 1}, 1);
  const Bytes b = Encode(WriteRequest{0, {5, 6, 7}}, 2);
  Bytes stream = a;
  stream.insert(stream.end(), b.begin(), b.end());
  FrameSplitter splitter;
  // Byte by byte: nothing until a frame is complete.
  std::vector<Bytes> frames;
  for (const std::uint8_t byte : stream) {
    splitter.Append(std::span<const std::uint8_t>(&byte, 1));
    while (auto next = splitter.Next()) frames.push_back(std::get<Bytes>(*next));
  }
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0], a);
  EXPECT_EQ(frames[1], b);
  EXPECT_EQ(splitter.buffered(), 0u);
  // All at once.
  FrameSplitter whole;
  whole.Append(stream);
  EXPECT_EQ(std::get<Bytes>(*whole.Next()), a);
  EXPECT_EQ(std::get<Bytes>(*whole.Next()), b);
  EXPECT_FALSE(whole.Next().has_value());
}

TEST(FrameSplitter, GarbageStreamsAreFramingErrors) {
  FrameSplitter http;
  const std::string get = "GET / HTTP/1.1\r\n";
  http.Append(
      std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(get.data()), get.size()));
  auto next = http.Next();
  ASSERT_TRUE(next.has_value());
  EXPECT_THAT(std::get<FramingError>(*next).reason, HasSubstr("protocol id"));

  FrameSplitter huge;
  huge.Append(Bytes{0, 1, 0, 0, 0x01, 0x00, 1});  // length 256
  EXPECT_THAT(std::get<FramingError>(*huge.Next()).reason, HasSubstr("outside 2..254"));
  FrameSplitter tiny;
  tiny.Append(Bytes{0, 1, 0, 0, 0x00, 0x01, 1});  // length 1: no function code
  EXPECT_TRUE(std::holds_alternative<FramingError>(*tiny.Next()));
}

}  // namespace
}  // namespace cranepick::plc::modbus
