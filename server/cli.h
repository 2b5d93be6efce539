// The server's verbs of the `morphd` binary: `morphd serve`.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "models/policy.h"
#include "proto/cli.h"
#include "proto/server.pb.h"

namespace morphd::server {

std::vector<cli::Verb> ServerVerbs();

// `morphd serve ARGS` (and `morphd-server ARGS`): parses the flags, serves until SIGINT/SIGTERM.
// Returns the process exit code (0 ok, 1 failure, 2 bad usage).
int RunServe(const std::vector<std::string>& args);

// The policy `serve` uses for `config`: the model file it names; else the shipped model under
// models/policies/ (looked for beside the working directory and the binary); else a random,
// untrained policy (logged plainly as such). `path` receives the file used ("" = random).
// Throws models::ModelFileError when a named or found file does not load.
std::shared_ptr<const models::Policy> LoadServePolicy(const proto::ServeConfig& config,
                                                      std::string* path);

}  // namespace morphd::server
