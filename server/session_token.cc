#include "server/session_token.h"

#include <sodium.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>

#include "proto/textproto.h"

namespace morphd::server {
namespace {

constexpr char kMagic[2] = {'M', 'T'};
constexpr uint8_t kVersion = 1;

void Put(std::string* out, const void* p, size_t n) { out->append(static_cast<const char*>(p), n); }
template <typename T>
void PutLe(std::string* out, T v) {  // x86-64 and aarch64 are little-endian
  static_assert(std::is_trivially_copyable_v<T>);
  Put(out, &v, sizeof v);
}

struct Reader {
  std::string_view s;
  size_t at = 0;
  bool ok = true;
  template <typename T>
  T Get() {
    T v{};
    if (at + sizeof v > s.size()) {
      ok = false;
      return v;
    }
    std::memcpy(&v, s.data() + at, sizeof v);
    at += sizeof v;
    return v;
  }
  std::string_view Bytes(size_t n) {
    if (at + n > s.size()) {
      ok = false;
      return {};
    }
    const auto v = s.substr(at, n);
    at += n;
    return v;
  }
};

wire::SessionKey Mac(std::string_view msg, const wire::SessionKey& key) {
  wire::SessionKey out{};
  crypto_auth(out.data(), reinterpret_cast<const unsigned char*>(msg.data()), msg.size(), key.data());
  return out;
}

}  // namespace

FleetSecret::FleetSecret(std::string_view secret) {
  if (secret.size() < kMinSecretBytes)
    throw ConfigError("the fleet secret must have at least " + std::to_string(kMinSecretBytes) +
                      " bytes, got " + std::to_string(secret.size()));
  if (sodium_init() < 0) throw ConfigError("libsodium cannot start");
  wire::SessionKey master{};
  crypto_generichash(master.data(), master.size(), reinterpret_cast<const unsigned char*>(secret.data()),
                     secret.size(), nullptr, 0);
  token_key_ = Mac("morphd session token v1", master);
  session_key_key_ = Mac("morphd session key v1", master);
  sodium_memzero(master.data(), master.size());
}

FleetSecret FleetSecret::Load(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw ConfigError("fleet_secret_file " + path + " cannot be read");
  std::stringstream ss;
  ss << f.rdbuf();
  std::string s = ss.str();
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ' || s.back() == '\t'))
    s.pop_back();
  try {
    return FleetSecret(s);
  } catch (const ConfigError& e) {
    throw ConfigError("fleet_secret_file " + path + ": " + e.what());
  }
}

std::string FleetSecret::Issue(const TokenClaims& c, wire::SessionKey* key) const {
  std::string t;
  Put(&t, kMagic, 2);
  PutLe<uint8_t>(&t, kVersion);
  PutLe<uint64_t>(&t, c.session_id);
  PutLe<uint64_t>(&t, c.expires_unix_s);
  PutLe<double>(&t, c.deadline_ms);
  PutLe<uint8_t>(&t, c.own_deadline ? 1 : 0);
  const std::string profile = c.profile.SerializeAsString();
  PutLe<uint16_t>(&t, static_cast<uint16_t>(std::min<size_t>(profile.size(), 1024)));
  Put(&t, profile.data(), std::min<size_t>(profile.size(), 1024));
  const std::string model = c.model_identity.substr(0, 255), name = c.robot_name.substr(0, 64);
  PutLe<uint8_t>(&t, static_cast<uint8_t>(model.size()));
  Put(&t, model.data(), model.size());
  PutLe<uint8_t>(&t, static_cast<uint8_t>(name.size()));
  Put(&t, name.data(), name.size());
  *key = Mac(t, session_key_key_);
  const auto tag = Mac(t, token_key_);
  Put(&t, tag.data(), tag.size());
  return t;
}

FleetSecret::Check FleetSecret::Verify(std::string_view token, uint64_t now_unix_s, TokenClaims* c,
                                       wire::SessionKey* key) const {
  if (token.size() < 2 + 1 + wire::kTagSize) return Check::kMalformed;
  const std::string_view body = token.substr(0, token.size() - wire::kTagSize);
  if (crypto_auth_verify(reinterpret_cast<const unsigned char*>(token.data() + body.size()),
                         reinterpret_cast<const unsigned char*>(body.data()), body.size(),
                         token_key_.data()) != 0)
    return Check::kBadTag;
  // Authentic from here on: written by a replica holding the secret.
  Reader r{body};
  const auto magic = r.Bytes(2);
  if (!r.ok || magic != std::string_view(kMagic, 2) || r.Get<uint8_t>() != kVersion) return Check::kMalformed;
  c->session_id = r.Get<uint64_t>();
  c->expires_unix_s = r.Get<uint64_t>();
  c->deadline_ms = r.Get<double>();
  c->own_deadline = r.Get<uint8_t>() != 0;
  const auto profile = r.Bytes(r.Get<uint16_t>());
  const auto model = r.Bytes(r.Get<uint8_t>());
  const auto name = r.Bytes(r.Get<uint8_t>());
  if (!r.ok || r.at != body.size() || !c->profile.ParseFromArray(profile.data(), static_cast<int>(profile.size())))
    return Check::kMalformed;
  c->model_identity = std::string(model);
  c->robot_name = std::string(name);
  *key = Mac(body, session_key_key_);
  return now_unix_s >= c->expires_unix_s ? Check::kExpired : Check::kOk;
}

uint64_t UnixSeconds() {
  return static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::seconds>(
                                   std::chrono::system_clock::now().time_since_epoch())
                                   .count());
}

}  // namespace morphd::server
