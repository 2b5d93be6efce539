#include "server/cli.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "proto/cli.pb.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "proto/tls.h"
#include "server/server.h"

namespace morphd::server {
namespace {

namespace fs = std::filesystem;

std::string FindShippedModel() {
  std::vector<fs::path> dirs = {fs::path("models/policies")};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    dirs.push_back(exe.parent_path() / "../../models/policies");  // build/bin -> source tree
    dirs.push_back(exe.parent_path() / "../share/morphd/policies");  // installed
  }
  for (const auto& d : dirs) {
    if (!fs::is_directory(d, ec)) continue;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(d, ec)) {
      const auto ext = e.path().extension().string();
      if (e.is_regular_file() && ext != ".md" && ext != ".txt" && ext != ".json") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    // Prefer a file named default*, else the first one
    for (const auto& f : files)
      if (f.filename().string().rfind("default", 0) == 0) return f.string();
    if (!files.empty()) return files.front().string();
  }
  return "";
}

}  // namespace

int RunServe(const std::vector<std::string>& argv) {
  proto::ServeConfig config;
  proto::ServeFlags flags;
  const cli::VerbUsage usage{
      "serve", "[--config server.txtpb] [--port_file ports.json] [--check] [--field=value ...]",
      "  Serves the policy to robots: control plane on TCP, data plane on UDP, Prometheus\n"
      "  metrics over HTTP (proto/README.md describes the protocol). SIGHUP reloads the model\n"
      "  file without dropping sessions, and the TLS files (certificate, key, CA, CRL) and the\n"
      "  allow list, ending sessions no longer allowed; SIGTERM drains (refuses new sessions,\n"
      "  tells the open ones to move, answers them until they left or drain_timeout_ms), then\n"
      "  exits; SIGINT shuts down at once (goodbye to every session, in-flight rows answered).\n"
      "  The metrics port serves /metrics, /healthz (liveness) and /readyz (readiness).\n"
      "  Beyond loopback it needs --tls.ca_file/cert_file/key_file and --allow_list\n"
      "  (`morphd certs`, deploy/README.md), or --insecure_no_tls for development.\n"
      "  Example config: server/configs/default.txtpb. `morphd-server` is the same verb as its\n"
      "  own binary (without the simulator or the trainer).\n"};
  if (auto rc = cli::ParseVerbArgs(usage, argv, &config, &flags)) return *rc;
  auto logger = log::Get("server");
  const std::string port_file = flags.port_file();
  const bool check = flags.check();
  try {
    log::Setup(config.log());
  } catch (const ConfigError& e) {
    return cli::UsageError(usage, e.what());
  }
  if (check) {  // validate config + model, print the effective config, serve nothing
    try {
      std::string path;
      auto policy = LoadServePolicy(config, &path);
      const auto o = ResolveSampleOptions(config.scheduler(), *policy);
      std::printf("%s# model %s, %s %d steps\nconfig ok\n", ToTextProto(config).c_str(),
                  policy->identity().c_str(), models::SamplerName(o.kind),
                  o.steps);
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "morphd serve: %s\n", e.what());
      return 1;
    }
  }
  // Signals go to this thread only (sigwait below); block them before any thread starts.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::string model_path;
  std::unique_ptr<Server> server;
  try {
    auto policy = LoadServePolicy(config, &model_path);
    server = std::make_unique<Server>(config, std::move(policy));
    server->Start();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd serve: %s\n", e.what());
    return 1;
  }
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    std::ofstream(tmp) << "{\"tcp\": " << server->tcp_port() << ", \"udp\": " << server->udp_port()
                       << ", \"metrics\": " << server->metrics_port() << "}\n";
    std::error_code ec;
    fs::rename(tmp, port_file, ec);
  }
  while (true) {
    int sig = 0;
    if (sigwait(&signals, &sig) != 0) continue;
    if (sig == SIGHUP) {
      try {
        server->ReloadTls();
      } catch (const std::exception& e) {
        logger->error("SIGHUP: TLS reload failed, the old certificates and allow list stay: {}",
                      e.what());
      }
      if (model_path.empty()) {
        logger->warn("SIGHUP: no model file to reload (serving an untrained random policy)");
        continue;
      }
      try {
        server->Reload(models::Policy::LoadFile(model_path));
        logger->info("SIGHUP: reloading {}", model_path);
      } catch (const std::exception& e) {
        logger->error("SIGHUP: reload of {} failed, the old model keeps serving: {}", model_path,
                      e.what());
      }
      continue;
    }
    if (sig == SIGTERM) {
      logger->info("SIGTERM: draining (up to {} ms), then shutting down", config.drain_timeout_ms());
      server->Drain(std::chrono::milliseconds(config.drain_timeout_ms()));
    } else {
      logger->info("SIGINT: shutting down");
    }
    break;
  }
  server->Shutdown();
  return 0;
}

namespace {

// `morphd certs`: a development fleet CA and its certificates, with the library the tests use.
int RunCerts(const std::vector<std::string>& argv) {
  const cli::VerbUsage usage{
      "certs", "ca|issue|revoke --dir D [flags]",
      "       morphd certs ca     --dir D [--name \"morphd fleet CA\"] [--days 3650]\n"
      "       morphd certs issue  --dir D --name CN --role server|robot [--san ip,dns,...]\n"
      "                           [--days 365]\n"
      "       morphd certs revoke --dir D --cert FILE [--days 30]\n"
      "  ca: D/ca.pem (the fleet CA, give it to every server and robot), D/ca.key (keep it\n"
      "      offline), an empty revocation list D/crl.pem.\n"
      "  issue: D/CN.pem and D/CN.key (0600) signed by the CA; a server certificate names the\n"
      "      addresses robots connect to (--san), a robot's CN is its identity on the allow list.\n"
      "  revoke: adds FILE to D/revoked.pem and rewrites D/crl.pem; then copy it to the\n"
      "      servers' tls.crl_file and send them SIGHUP.\n"
      "  Development CA only: for a fleet, keep the CA key on an offline machine.\n"};
  proto::CertsFlags flags;
  if (argv.empty() || argv[0].rfind("--", 0) == 0) {
    if (cli::WantsHelp(argv)) return *cli::ParseVerbArgs(usage, argv, nullptr, &flags);
    return cli::UsageError(usage, "name a command first: ca, issue or revoke (see --help)");
  }
  const std::string what = argv[0];
  if (auto rc = cli::ParseVerbArgs(usage, {argv.begin() + 1, argv.end()}, nullptr, &flags))
    return *rc;
  const std::string dir = flags.dir(), name = flags.name(), role = flags.role(),
                    san = flags.san(), cert = flags.cert();
  try {
    if (dir.empty()) throw ConfigError("--dir is needed");
    fs::create_directories(dir);
    const auto in = [&](const std::string& f) { return (fs::path(dir) / f).string(); };
    const auto ca = [&] {
      return tls::KeyPair{tls::ReadFile(in("ca.key"), "CA key"), tls::ReadFile(in("ca.pem"), "CA certificate")};
    };
    const int days = flags.days();  // 0 = the command's default
    if (days < 0 || days > 36500)
      throw ConfigError("--days must be in [1, 36500], got " + std::to_string(days));
    if (what == "ca") {
      if (fs::exists(in("ca.key"))) throw ConfigError(in("ca.key") + " exists already: not overwritten");
      const auto k = tls::MakeCa(name.empty() ? "morphd fleet CA" : name, days ? days : 3650);
      tls::WriteFile(in("ca.key"), k.key_pem, true);
      tls::WriteFile(in("ca.pem"), k.cert_pem, false);
      tls::WriteFile(in("revoked.pem"), "", false);
      tls::WriteFile(in("crl.pem"), tls::MakeCrl(k, {}), false);
      std::printf("wrote %s, %s (keep it secret), %s\n", in("ca.pem").c_str(), in("ca.key").c_str(),
                  in("crl.pem").c_str());
    } else if (what == "issue") {
      if (name.empty() || name.find('/') != std::string::npos)
        throw ConfigError("--name must be set and be a plain name (it becomes the file name)");
      if (role != "server" && role != "robot") throw ConfigError("--role must be server or robot");
      tls::IssueOptions o{name, role == "server" ? tls::Role::kServer : tls::Role::kRobot,
                          cli::SplitList(san), days ? days : 365};
      if (o.role == tls::Role::kServer && o.names.empty())
        throw ConfigError("a server certificate needs --san (the addresses or names robots connect to)");
      const auto k = tls::Issue(ca(), o);
      tls::WriteFile(in(name + ".key"), k.key_pem, true);
      tls::WriteFile(in(name + ".pem"), k.cert_pem, false);
      std::printf("wrote %s and %s (%s '%s', serial %s)\n", in(name + ".pem").c_str(),
                  in(name + ".key").c_str(), role.c_str(), name.c_str(), tls::SerialHex(k.cert_pem).c_str());
    } else if (what == "revoke") {
      if (cert.empty()) throw ConfigError("--cert FILE is needed");
      const std::string pem = tls::ReadFile(cert, "--cert");
      std::string all = fs::exists(in("revoked.pem")) ? tls::ReadFile(in("revoked.pem"), "revoked list") : "";
      all += pem;
      std::vector<std::string> list;
      for (size_t i = 0; (i = all.find("-----BEGIN CERTIFICATE-----", i)) != std::string::npos;) {
        const std::string end = "-----END CERTIFICATE-----";
        const size_t j = all.find(end, i);
        if (j == std::string::npos) break;
        list.push_back(all.substr(i, j + end.size() - i) + "\n");
        i = j;
      }
      const auto k = ca();
      const std::string crl = tls::MakeCrl(k, list, days ? days : 30);
      tls::WriteFile(in("revoked.pem"), all, false);
      tls::WriteFile(in("crl.pem"), crl, false);
      std::printf("revoked '%s' (serial %s): %s lists %zu certificates; copy it to the servers' "
                  "tls.crl_file and send them SIGHUP\n",
                  tls::CommonName(pem).c_str(), tls::SerialHex(pem).c_str(), in("crl.pem").c_str(),
                  list.size());
    } else {
      throw ConfigError("unknown certs command '" + what + "' (ca, issue, revoke)");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd certs: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

std::shared_ptr<const models::Policy> LoadServePolicy(const proto::ServeConfig& config,
                                                      std::string* path) {
  auto logger = log::Get("server");
  *path = config.model().empty() ? FindShippedModel() : config.model();
  if (!path->empty()) {
    auto p = models::Policy::LoadFile(*path);
    logger->info("model {} from {}", p->identity(), *path);
    return p;
  }
  proto::ModelArchitecture arch;
  auto p = models::Policy::CreateRandom(arch, config.random_model_seed());
  logger->warn("no model file given or found under models/policies/: serving an UNTRAINED, "
               "randomly initialised policy ({}, seed {}); its actions are meaningless",
               p->identity(), config.random_model_seed());
  return p;
}

std::vector<cli::Verb> ServerVerbs() {
  return {{"serve", "serve the policy to robots (TCP control, UDP data, Prometheus metrics)",
           RunServe},
          {"certs", "make a development fleet CA, issue server and robot certificates, revoke them",
           RunCerts}};
}

}  // namespace morphd::server
