// Internals of the farm shared by its files (sim/farm/): the command schedule, the config's
// normal form, the in-process server and the run's certificates. farm.h is the contract.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "proto/farm.pb.h"
#include "proto/gait.h"
#include "proto/server.pb.h"
#include "proto/config.pb.h"
#include "sim/farm/farm.h"

namespace morphd::models {
class Policy;
}
namespace morphd::server {
class Server;
}

namespace morphd::farm {

// farm_config.cc: the config as RunFarm reads it, and its command schedules.
struct Segment {
  double start_s;
  double vx, vy, wz;
  std::string gait;
  Gait g;
  double frequency;
};

// `robots: "go1=2,stoch5"` made into groups; one default command when none is given.
// Throws ConfigError naming what is wrong.
proto::FarmConfig Normalised(const proto::FarmConfig& in);
// The schedule of `cs` (a trot at rest from 0 s unless it starts there); throws ConfigError
// naming `where`.
std::vector<Segment> Segments(const google::protobuf::RepeatedPtrField<proto::FarmCommand>& cs,
                              const std::string& where);
double ControlPeriod(const proto::FarmConfig& c);

// farm_server.cc: the in-process server and its restart.
class InProcessServer {
 public:
  explicit InProcessServer(const proto::ServeConfig& config);
  ~InProcessServer();
  void Stop();
  // Starts it again; retries the bind for up to 2 s (the old sockets may linger).
  void Restart();
  uint16_t tcp_port() const { return static_cast<uint16_t>(config_.tcp_port()); }
  std::string identity() const;
  bool trained() const { return trained_; }
  const std::string& sampler() const { return sampler_; }

 private:
  proto::ServeConfig config_;
  std::shared_ptr<const models::Policy> policy_;
  std::unique_ptr<server::Server> server_;
  std::mutex mu_;
  bool trained_ = false;
  std::string sampler_;
};

// --tls: a CA, the server's and every robot's certificate and the allow list, made for this run
// in a temporary directory (removed by the destructor).
struct FarmPki {
  std::string dir;
  proto::TlsConfig server;
  std::vector<proto::TlsConfig> robots;  // in the order the robots are made
  std::string allow_list;

  explicit FarmPki(const proto::FarmConfig& c);
  ~FarmPki();
};

// The in-process server (serve = true, with the run's certificates under --tls) or the external
// address the robots use; fills the report's server, model and sampler.
std::unique_ptr<InProcessServer> StartServer(const proto::FarmConfig& c, const FarmPki* pki,
                                             FarmReport* report, std::string* host_out,
                                             uint32_t* port_out);

}  // namespace morphd::farm
