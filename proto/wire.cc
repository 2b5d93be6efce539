#include "proto/wire.h"

#include <google/protobuf/message_lite.h>
#include <sodium.h>

#include <cstdlib>
#include <cstring>
#include <mutex>

namespace morphd::wire {
namespace {

static_assert(crypto_auth_BYTES == kTagSize && crypto_auth_KEYBYTES == kKeySize);

void EnsureSodium() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (sodium_init() < 0) std::abort();  // libsodium cannot run: nothing is safe to do
  });
}

}  // namespace

std::string_view DatagramErrorName(DatagramError e) {
  switch (e) {
    case DatagramError::kNone: return "none";
    case DatagramError::kTooShort: return "too_short";
    case DatagramError::kTooLong: return "too_long";
    case DatagramError::kBadMagic: return "bad_magic";
    case DatagramError::kBadVersion: return "bad_version";
    case DatagramError::kBadKind: return "bad_kind";
    case DatagramError::kBadMac: return "bad_mac";
  }
  return "unknown";
}

void SealDatagram(DatagramKind kind, uint64_t session_id, const SessionKey& key,
                  std::string_view payload, std::string* out) {
  EnsureSodium();
  out->resize(kHeaderSize + payload.size() + kTagSize);
  auto* p = reinterpret_cast<unsigned char*>(out->data());
  // Header: "MD", version, kind, session id little-endian
  p[0] = 'M';
  p[1] = 'D';
  p[2] = kDatagramVersion;
  p[3] = static_cast<uint8_t>(kind);
  for (int i = 0; i < 8; ++i) p[4 + i] = static_cast<uint8_t>(session_id >> (8 * i));
  if (!payload.empty()) std::memcpy(p + kHeaderSize, payload.data(), payload.size());
  // Tag over everything before it
  const size_t body = kHeaderSize + payload.size();
  crypto_auth(p + body, p, body, key.data());
}

DatagramError PeekDatagram(std::span<const uint8_t> d, DatagramKind expected,
                           DatagramHeader* header) {
  if (d.size() > kMaxDatagram) return DatagramError::kTooLong;
  if (d.size() < kHeaderSize + kTagSize) return DatagramError::kTooShort;
  if (d[0] != 'M' || d[1] != 'D') return DatagramError::kBadMagic;
  if (d[2] != kDatagramVersion) return DatagramError::kBadVersion;
  if (d[3] != static_cast<uint8_t>(expected)) return DatagramError::kBadKind;
  uint64_t id = 0;
  for (int i = 0; i < 8; ++i) id |= static_cast<uint64_t>(d[4 + i]) << (8 * i);
  header->kind = expected;
  header->session_id = id;
  return DatagramError::kNone;
}

DatagramError OpenDatagram(std::span<const uint8_t> d, const SessionKey& key,
                           std::string_view* payload) {
  EnsureSodium();
  if (d.size() < kHeaderSize + kTagSize) return DatagramError::kTooShort;
  const size_t body = d.size() - kTagSize;
  if (crypto_auth_verify(d.data() + body, d.data(), body, key.data()) != 0)
    return DatagramError::kBadMac;
  *payload = std::string_view(reinterpret_cast<const char*>(d.data()) + kHeaderSize,
                              body - kHeaderSize);
  return DatagramError::kNone;
}

SessionKey RandomKey() {
  EnsureSodium();
  SessionKey k;
  randombytes_buf(k.data(), k.size());
  return k;
}

uint64_t RandomSessionId() {
  EnsureSodium();
  uint64_t id = 0;
  while (id == 0) randombytes_buf(&id, sizeof(id));
  return id;
}

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t RequestSeed(uint64_t session_id, uint64_t sequence) {
  return SplitMix64(session_id ^ SplitMix64(sequence));
}

void AppendFrame(const google::protobuf::MessageLite& msg, std::string* out) {
  const size_t n = msg.ByteSizeLong();
  const size_t at = out->size();
  out->resize(at + 4 + n);
  auto* p = reinterpret_cast<unsigned char*>(out->data() + at);
  p[0] = static_cast<unsigned char>(n >> 24);
  p[1] = static_cast<unsigned char>(n >> 16);
  p[2] = static_cast<unsigned char>(n >> 8);
  p[3] = static_cast<unsigned char>(n);
  msg.SerializeWithCachedSizesToArray(p + 4);
}

FrameReader::Result FrameReader::Next(std::string* frame) {
  const size_t avail = buffer_.size() - offset_;
  if (avail < 4) return Result::kNeedMore;
  const auto* p = reinterpret_cast<const unsigned char*>(buffer_.data() + offset_);
  const size_t n = (size_t{p[0]} << 24) | (size_t{p[1]} << 16) | (size_t{p[2]} << 8) | p[3];
  if (n > kMaxFrame) return Result::kOversized;
  if (avail < 4 + n) return Result::kNeedMore;
  frame->assign(buffer_.data() + offset_ + 4, n);
  offset_ += 4 + n;
  // Compact once the consumed prefix dominates
  if (offset_ == buffer_.size()) {
    buffer_.clear();
    offset_ = 0;
  } else if (offset_ > 4096 && offset_ * 2 > buffer_.size()) {
    buffer_.erase(0, offset_);
    offset_ = 0;
  }
  return Result::kFrame;
}

}  // namespace morphd::wire
