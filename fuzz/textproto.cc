// libFuzzer target: the text-format config loader (proto/textproto.h) on the configs an
// operator writes: ServeConfig, RobotDaemonConfig, FarmConfig, AllowList (first byte picks).
// Bad input must come back as ConfigError, nothing else.
#include <cstddef>
#include <cstdint>
#include <string>

#include "proto/client.pb.h"
#include "proto/config.pb.h"
#include "proto/farm.pb.h"
#include "proto/server.pb.h"
#include "proto/textproto.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  morphd::proto::ServeConfig serve;
  morphd::proto::RobotDaemonConfig daemon;
  morphd::proto::FarmConfig farm;
  morphd::proto::AllowList allow;
  google::protobuf::Message* msgs[] = {&serve, &daemon, &farm, &allow};
  google::protobuf::Message* m = msgs[data[0] % 4];
  try {
    morphd::ParseTextProto(text, "fuzz.txtpb", m);
    (void)morphd::ToTextProto(*m);
  } catch (const morphd::ConfigError&) {
  }
  return 0;
}
