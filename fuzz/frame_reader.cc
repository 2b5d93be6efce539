// libFuzzer target: the TCP frame reader (proto/wire.h FrameReader) fed the input in chunks,
// each complete frame parsed as a ControlMessage, as the server and the robots do.
#include <cstddef>
#include <cstdint>
#include <string>

#include "proto/wire.h"
#include "proto/wire.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const size_t chunk = 1 + data[0] % 64;  // split points vary with the first byte
  morphd::wire::FrameReader reader;
  std::string frame;
  morphd::proto::ControlMessage m;
  for (size_t off = 1; off < size; off += chunk) {
    reader.Append(std::string_view(reinterpret_cast<const char*>(data) + off,
                                   std::min(chunk, size - off)));
    while (true) {
      const auto r = reader.Next(&frame);
      if (r != morphd::wire::FrameReader::Result::kFrame) {
        if (r == morphd::wire::FrameReader::Result::kOversized) return 0;  // the peer is cut off
        break;
      }
      if (frame.size() > 65536) __builtin_trap();  // the documented bound
      if (m.ParseFromString(frame)) {
        std::string again;
        morphd::wire::AppendFrame(m, &again);  // what a reply would cost
      }
    }
  }
  return 0;
}
