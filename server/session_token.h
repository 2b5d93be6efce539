// Session tokens that any replica of a fleet can verify (deploy/README.md, "Sessions any
// replica can answer"). With a fleet secret (ServeConfig.fleet_secret_file, the same file in
// every replica), the replica that answers a Hello gives the robot, beside the session id and
// key, a token: what that replica checked and granted (session id, expiry, the robot's
// profile, the granted deadline, the model identity, the robot's name), authenticated with a
// key derived from the fleet secret; and the session key itself is derived from the secret
// and the token's body. The robot puts the token in every observation; a replica that has no
// such session verifies the token, derives the key, checks the datagram's MAC with it and
// serves the robot as the issuing replica would, with no state shared between replicas.
//
// Layout of a token (little-endian):
//   "MT" | version u8 = 1 | session_id u64 | expires_unix_s u64 | deadline_ms f64 |
//   own_deadline u8 | profile_len u16 | RobotProfile bytes | model_len u8 | model identity |
//   name_len u8 | robot name | tag (32 bytes)
// tag = HMAC-SHA-512-256(token key, every byte before it); session key = HMAC-SHA-512-256(
// session-key key, every byte before the tag); both keys are HMACs of fixed labels under
// BLAKE2b-256(fleet secret).
//
// Immutable after construction; thread-safe. Never throws on bad tokens (Verify returns why).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "proto/robot.pb.h"
#include "proto/wire.h"

namespace morphd::server {

struct TokenClaims {
  uint64_t session_id = 0;
  uint64_t expires_unix_s = 0;  // wall clock (the replicas' clocks agree to NTP's accuracy)
  double deadline_ms = 0;
  bool own_deadline = false;
  proto::RobotProfile profile;
  std::string model_identity;  // Policy::identity() of the model the session was opened on
  std::string robot_name;
};

class FleetSecret {
 public:
  static constexpr size_t kMinSecretBytes = 32;
  // The secret as its bytes (at least kMinSecretBytes). Throws ConfigError otherwise.
  explicit FleetSecret(std::string_view secret);
  // Reads the secret from `path` (trailing whitespace ignored: a file written by `head -c 48
  // /dev/urandom | base64` works). Throws ConfigError naming the file.
  static FleetSecret Load(const std::string& path);

  // The token for `claims`, and the session key that goes with it.
  std::string Issue(const TokenClaims& claims, wire::SessionKey* key) const;

  enum class Check { kOk, kMalformed, kBadTag, kExpired };
  // Verifies `token`'s tag and expiry against `now_unix_s`; fills `claims` and `key` on kOk and
  // on kExpired (an authentic token: the replica may say so to the robot).
  Check Verify(std::string_view token, uint64_t now_unix_s, TokenClaims* claims,
               wire::SessionKey* key) const;

 private:
  wire::SessionKey token_key_{}, session_key_key_{};
};

// Seconds since the Unix epoch (the tokens' clock).
uint64_t UnixSeconds();

}  // namespace morphd::server
