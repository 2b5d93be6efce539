#include "clients/stoch5_wire.h"

#include <cstdio>
#include <cstring>

#include "clients/go1_wire.h"

namespace morphd::clients::stoch5 {
namespace {

template <typename T>
void Put(uint8_t* p, const T& v) {
  std::memcpy(p, &v, sizeof(T));
}
template <typename T>
void Get(const uint8_t* p, T* v) {
  std::memcpy(v, p, sizeof(T));
}

std::string Check(const char* what, std::span<const uint8_t> in, std::size_t size,
                  uint32_t magic) {
  char buf[192];
  if (in.size() < 4) {
    std::snprintf(buf, sizeof buf, "%s: %zu bytes, expected %zu", what, in.size(), size);
    return buf;
  }
  uint32_t m, crc;
  Get(in.data(), &m);
  if (m != magic) {
    // Same kind of packet ("S5C" / "S5S"), another layout version: say so by name.
    if ((m & 0x00ffffffu) == (magic & 0x00ffffffu) && (m >> 24) >= '0' && (m >> 24) <= '9') {
      std::snprintf(buf, sizeof buf,
                    "%s: layout version %c (magic %.4s); this daemon speaks version %d "
                    "(clients/stoch5_wire.h)",
                    what, static_cast<char>(m >> 24), reinterpret_cast<const char*>(in.data()),
                    kLayoutVersion);
      return buf;
    }
    std::snprintf(buf, sizeof buf, "%s: bad magic 0x%08x", what, m);
    return buf;
  }
  if (in.size() != size) {
    std::snprintf(buf, sizeof buf, "%s: %zu bytes, expected %zu", what, in.size(), size);
    return buf;
  }
  Get(in.data() + size - 4, &crc);
  const uint32_t want = go1::Crc32Words(in.data(), (size - 4) / 4);
  if (crc != want) {
    std::snprintf(buf, sizeof buf, "%s: checksum 0x%08x != computed 0x%08x", what, crc, want);
    return buf;
  }
  return "";
}

}  // namespace

void EncodeCommand(const Command& c, std::span<uint8_t, kCommandSize> out) {
  uint8_t* p = out.data();
  std::memset(p, 0, kCommandSize);
  Put(p, kCommandMagic);
  Put(p + 4, c.sequence);
  Put(p + 8, c.flags);
  Put(p + 12, c.q);
  Put(p + 60, c.kp);
  Put(p + 108, c.kd);
  Put(p + 172, go1::Crc32Words(p, 43));
}

void EncodeState(const State& s, std::span<uint8_t, kStateSize> out) {
  uint8_t* p = out.data();
  std::memset(p, 0, kStateSize);
  Put(p, kStateMagic);
  Put(p + 4, s.sequence);
  Put(p + 8, s.time_us);
  Put(p + 16, s.quaternion);
  Put(p + 32, s.gyro);
  Put(p + 44, s.accel);
  Put(p + 56, s.rpy);
  Put(p + 68, s.q);
  Put(p + 116, s.dq);
  Put(p + 164, s.tau);
  Put(p + 212, s.foot_force);
  Put(p + 264, go1::Crc32Words(p, 66));
}

std::string DecodeCommand(std::span<const uint8_t> in, Command* c) {
  if (auto e = Check("Stoch5 command", in, kCommandSize, kCommandMagic); !e.empty()) return e;
  const uint8_t* p = in.data();
  Get(p + 4, &c->sequence);
  Get(p + 8, &c->flags);
  Get(p + 12, &c->q);
  Get(p + 60, &c->kp);
  Get(p + 108, &c->kd);
  return "";
}

std::string DecodeState(std::span<const uint8_t> in, State* s) {
  if (auto e = Check("Stoch5 state", in, kStateSize, kStateMagic); !e.empty()) return e;
  const uint8_t* p = in.data();
  Get(p + 4, &s->sequence);
  Get(p + 8, &s->time_us);
  Get(p + 16, &s->quaternion);
  Get(p + 32, &s->gyro);
  Get(p + 44, &s->accel);
  Get(p + 56, &s->rpy);
  Get(p + 68, &s->q);
  Get(p + 116, &s->dq);
  Get(p + 164, &s->tau);
  Get(p + 212, &s->foot_force);
  return "";
}

}  // namespace morphd::clients::stoch5
