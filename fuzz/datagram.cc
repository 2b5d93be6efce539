// libFuzzer target: the UDP datagram opener (proto/wire.h PeekDatagram / OpenDatagram) and the
// Observation parse behind it. First byte 0: the rest is a raw datagram (envelope and MAC
// checks); 1: the rest is a payload sealed with the test key, so the parse is reached.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "proto/wire.h"
#include "proto/wire.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  morphd::wire::SessionKey key{};
  for (size_t i = 0; i < key.size(); ++i) key[i] = static_cast<uint8_t>(i);
  std::string sealed;
  std::span<const uint8_t> d(data + 1, size - 1);
  if (data[0] & 1) {
    morphd::wire::SealDatagram(morphd::wire::DatagramKind::kObservation, 0x0123456789abcdefull, key,
                               std::string(reinterpret_cast<const char*>(data) + 1, size - 1), &sealed);
    d = std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(sealed.data()), sealed.size());
  }
  if (d.size() > morphd::wire::kMaxDatagram) return 0;  // the server drops these before opening
  morphd::wire::DatagramHeader h;
  if (morphd::wire::PeekDatagram(d, morphd::wire::DatagramKind::kObservation, &h) !=
      morphd::wire::DatagramError::kNone)
    return 0;
  std::string_view payload;
  if (morphd::wire::OpenDatagram(d, key, &payload) != morphd::wire::DatagramError::kNone) {
    if (data[0] & 1) __builtin_trap();  // sealed with this key: must open
    return 0;
  }
  morphd::proto::Observation o;
  (void)o.ParseFromArray(payload.data(), static_cast<int>(payload.size()));
  return 0;
}
