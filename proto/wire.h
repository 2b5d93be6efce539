// Codec helpers for the wire protocol (proto/wire.proto, described in proto/README.md):
// the UDP datagram envelope with its HMAC, the TCP length-prefixed framing, and the rule that
// derives each request's sampling seed. Used by the server, the clients and the load
// generator, so that the byte layout exists once. Thin (robot-side code may use it).
//
// Pure functions and one small stateful FrameReader (not thread-safe; one per connection).
// Nothing here throws on bad input: malformed bytes come back as error values.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace google::protobuf {
class MessageLite;
}

namespace morphd::wire {

inline constexpr uint32_t kProtocolVersion = 1;  // Hello.protocol_version
inline constexpr uint8_t kDatagramVersion = 1;   // byte 2 of every datagram
inline constexpr size_t kHeaderSize = 12;        // magic(2) version(1) kind(1) session(8)
inline constexpr size_t kTagSize = 32;           // HMAC-SHA-512-256
inline constexpr size_t kKeySize = 32;
inline constexpr size_t kMaxDatagram = 4096;     // larger datagrams are dropped unread
inline constexpr size_t kMaxFrame = 65536;       // TCP frame payload limit, bytes

enum class DatagramKind : uint8_t { kObservation = 1, kAction = 2 };

using SessionKey = std::array<uint8_t, kKeySize>;

// Why a datagram was rejected (also the `reason` label of the server's drop counter).
enum class DatagramError {
  kNone = 0,
  kTooShort,    // shorter than header + tag
  kTooLong,     // longer than kMaxDatagram
  kBadMagic,    // not "MD"
  kBadVersion,  // datagram version byte is not kDatagramVersion
  kBadKind,     // kind byte is not the one expected
  kBadMac,      // tag does not verify under the session key
};
std::string_view DatagramErrorName(DatagramError e);  // "too_short", "bad_mac", ...

struct DatagramHeader {
  DatagramKind kind = DatagramKind::kObservation;
  uint64_t session_id = 0;
};

// Builds [magic][version][kind][session id LE][payload][tag] into `out` (resized).
void SealDatagram(DatagramKind kind, uint64_t session_id, const SessionKey& key,
                  std::string_view payload, std::string* out);

// Reads and checks the header (length, magic, version, kind == expected) without the key.
DatagramError PeekDatagram(std::span<const uint8_t> datagram, DatagramKind expected,
                           DatagramHeader* header);

// Verifies the tag (constant time) and returns the payload bytes (a view into `datagram`).
// Call PeekDatagram first. Returns kBadMac on a wrong tag.
DatagramError OpenDatagram(std::span<const uint8_t> datagram, const SessionKey& key,
                           std::string_view* payload);

// A fresh random key (libsodium randombytes) and a random non-zero session id.
SessionKey RandomKey();
uint64_t RandomSessionId();

// The sampling seed of the request (session_id, sequence): SplitMix64(session_id ^
// SplitMix64(sequence)), with SplitMix64 as in Vigna's reference (documented in
// proto/README.md). A direct call of the sampler with this seed reproduces the server's action.
uint64_t SplitMix64(uint64_t x);
uint64_t RequestSeed(uint64_t session_id, uint64_t sequence);

// --- TCP framing: [u32 big-endian length][message bytes], length <= kMaxFrame -------------

// Appends one frame holding `msg` to `out`.
void AppendFrame(const google::protobuf::MessageLite& msg, std::string* out);

// Accumulates bytes from a stream and cuts them into frames.
class FrameReader {
 public:
  enum class Result { kNeedMore, kFrame, kOversized };
  // Adds received bytes.
  void Append(std::string_view bytes) { buffer_.append(bytes); }
  // Extracts the next complete frame's payload into `frame`. kOversized is final: the
  // connection must be closed (the stream can no longer be resynchronised).
  Result Next(std::string* frame);
  size_t buffered() const { return buffer_.size(); }

 private:
  std::string buffer_;
  size_t offset_ = 0;
};

}  // namespace morphd::wire
