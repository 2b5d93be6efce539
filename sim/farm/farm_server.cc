// The farm's server side: the in-process policy server (started, stopped and restarted on the
// same ports during a run) or the external address, and the certificates of a --tls run.
#include <chrono>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <thread>

#include <stdlib.h>

#include "proto/logging.h"
#include "proto/textproto.h"
#include "proto/tls.h"
#include "server/cli.h"
#include "server/scheduler.h"
#include "server/server.h"
#include "sim/farm/farm_internal.h"
#include "sim/farm/farm_world.h"

namespace morphd::farm {

InProcessServer::InProcessServer(const proto::ServeConfig& config) : config_(config) {
  std::string path;
  policy_ = server::LoadServePolicy(config_, &path);
  trained_ = !path.empty();
  const auto o = server::ResolveSampleOptions(config_.scheduler(), *policy_);
  sampler_ = models::SamplerName(o.kind) + std::to_string(o.steps);
  server_ = std::make_unique<server::Server>(config_, policy_);
  server_->Start();
  // Restarts come back on the same ports, so robots reconnect to the address they know.
  config_.set_tcp_port(server_->tcp_port());
  config_.set_udp_port(server_->udp_port());
}

InProcessServer::~InProcessServer() { Stop(); }

void InProcessServer::Stop() {
  std::lock_guard<std::mutex> lock(mu_);
  if (server_) server_->Shutdown();
  server_.reset();
}

void InProcessServer::Restart() {
  std::string last;
  for (int i = 0; i < 40; ++i) {
    try {
      auto s = std::make_unique<server::Server>(config_, policy_);
      s->Start();
      std::lock_guard<std::mutex> lock(mu_);
      server_ = std::move(s);
      return;
    } catch (const std::exception& e) {
      last = e.what();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  throw std::runtime_error("the in-process server did not come back: " + last);
}

std::string InProcessServer::identity() const { return policy_->identity(); }

FarmPki::FarmPki(const proto::FarmConfig& c) {
  std::string tmpl = (std::filesystem::temp_directory_path() / "morphd-farm-pki-XXXXXX").string();
  if (!::mkdtemp(tmpl.data())) throw std::runtime_error("farm --tls: cannot make a temporary directory");
  dir = tmpl;
  const auto ca = tls::MakeCa("morphd farm CA", 1);
  const auto write = [&](const std::string& name, const std::string& s, bool secret) {
    tls::WriteFile(dir + "/" + name, s, secret);
    return dir + "/" + name;
  };
  const std::string ca_file = write("ca.pem", ca.cert_pem, false);
  auto config = [&](const std::string& name, const tls::KeyPair& k) {
    proto::TlsConfig t;
    t.set_ca_file(ca_file);
    t.set_cert_file(write(name + ".pem", k.cert_pem, false));
    t.set_key_file(write(name + ".key", k.key_pem, true));
    return t;
  };
  server = config("server", tls::Issue(ca, {"farm-server", tls::Role::kServer, {"127.0.0.1"}, 1}));
  proto::AllowList allow;
  std::map<std::string, int> per_kind;
  for (const auto& g : c.group()) {
    const proto::RobotDescription desc = LoadFarmRobot(g.robot());
    for (int i = 0; i < g.count(); ++i) {
      const std::string id = "farm-" + g.robot() + "-" + std::to_string(per_kind[g.robot()]++);
      robots.push_back(config(id, tls::Issue(ca, {id, tls::Role::kRobot, {}, 1})));
      auto* r = allow.add_robot();
      r->set_identity(id);
      r->set_robot(desc.name());
      *r->mutable_profile() = desc.profile();
    }
  }
  allow_list = write("allow.txtpb", ToTextProto(allow), false);
}

FarmPki::~FarmPki() {
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

// The in-process server (serve = true, with the run's certificates under --tls) or the external
// address the robots use; fills the report's server, model and sampler.
std::unique_ptr<InProcessServer> StartServer(const proto::FarmConfig& c, const FarmPki* pki,
                                             FarmReport* report, std::string* host_out,
                                             uint32_t* port_out) {
  std::unique_ptr<InProcessServer> srv;
  std::string host = c.host();
  uint32_t port = c.tcp_port();
  if (c.serve()) {
    proto::ServeConfig sc = c.server();
    if (!sc.has_bind_address()) sc.set_bind_address("127.0.0.1");
    if (!sc.has_tcp_port()) sc.set_tcp_port(0);
    if (!sc.has_udp_port()) sc.set_udp_port(0);
    if (!sc.has_metrics_port()) sc.set_metrics_port(-1);
    if (!sc.has_max_sessions()) sc.set_max_sessions(1024);
    sc.set_credential(c.daemon().session().credential());
    if (pki) {
      *sc.mutable_tls() = pki->server;
      sc.set_allow_list(pki->allow_list);
    }
    srv = std::make_unique<InProcessServer>(sc);
    host = "127.0.0.1";
    port = srv->tcp_port();
    report->server = "in-process 127.0.0.1:" + std::to_string(port);
    report->model = srv->identity();
    report->trained_model = srv->trained();
    report->sampler = srv->sampler();
    if (!srv->trained())
      log::Get("farm")->info(
          "the in-process server runs an UNTRAINED random policy (no model file found): "
          "latency and counters are real, walking metrics are not a policy's");
  } else {
    report->server = c.daemon().session().server_size()
                        ? c.daemon().session().server(0).host() + ":" +
                              std::to_string(c.daemon().session().server(0).tcp_port())
                        : host + ":" + std::to_string(port);
  }
  *host_out = host;
  *port_out = port;
  return srv;
}

}  // namespace morphd::farm
