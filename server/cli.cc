#include "server/cli.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "proto/logging.h"
#include "proto/textproto.h"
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

std::string TakeFlag(std::vector<std::string>* args, const std::string& name) {
  std::string value;
  std::vector<std::string> rest;
  for (size_t i = 0; i < args->size(); ++i) {
    const std::string& a = (*args)[i];
    if (a == "--" + name && i + 1 < args->size()) {
      value = (*args)[++i];
    } else if (a.rfind("--" + name + "=", 0) == 0) {
      value = a.substr(name.size() + 3);
    } else {
      rest.push_back(a);
    }
  }
  *args = rest;
  return value;
}

int RunServe(const std::vector<std::string>& argv) {
  proto::ServeConfig config;
  if (cli::WantsHelp(argv)) {
    std::printf(
        "usage: morphd serve [--config server.txtpb] [--port_file ports.json] [--check]\n"
        "                    [--field=value ...]\n"
        "  Serves the policy to robots: control plane on TCP, data plane on UDP, Prometheus\n"
        "  metrics over HTTP (proto/README.md describes the protocol). SIGHUP reloads the model\n"
        "  file without dropping sessions; SIGINT / SIGTERM shut down gracefully.\n"
        "  --port_file writes {\"tcp\":..,\"udp\":..,\"metrics\":..} once listening.\n"
        "  --check validates the config and the model, prints the effective config, exits.\n"
        "  Example config: server/configs/default.txtpb.\n\n"
        "flags (proto/server.proto ServeConfig):\n%s",
        DescribeFlags(config).c_str());
    return 0;
  }
  auto logger = log::Get("server");
  std::vector<std::string> args = argv;
  std::string port_file;
  bool check = false;
  try {
    const std::string config_path = TakeFlag(&args, "config");
    port_file = TakeFlag(&args, "port_file");
    for (auto it = args.begin(); it != args.end(); ++it)
      if (*it == "--check") {
        check = true;
        args.erase(it);
        break;
      }
    if (!config_path.empty()) LoadTextProtoFile(config_path, &config);
    const auto rest = ApplyFlagOverrides(&config, args);
    if (!rest.empty()) throw ConfigError("unexpected argument '" + rest.front() + "'");
    log::Setup(config.log());
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd serve: %s\n", e.what());
    return 2;
  }
  if (check) {  // validate config + model, print the effective config, serve nothing
    try {
      std::string path;
      auto policy = LoadServePolicy(config, &path);
      const auto o = ResolveSampleOptions(config.scheduler(), *policy);
      std::printf("%s# model %s, %s %d steps\nconfig ok\n", ToTextProto(config).c_str(),
                  policy->identity().c_str(), o.kind == models::SamplerKind::kDdpm ? "ddpm" : "ddim",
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
    logger->info("{}: shutting down", sig == SIGINT ? "SIGINT" : "SIGTERM");
    break;
  }
  server->Shutdown();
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
           RunServe}};
}

}  // namespace morphd::server
