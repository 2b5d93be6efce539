// `morphd report`: the paper's experiments (MorphDLoco Figs. 3-4 and its claims) run on the
// shipped models and written as one folder: report.md (Markdown tables, each figure beside the
// command lines that made it, the model identities and seeds), its SVG figures and the JSON of
// every evaluation table and farm run (proto/results.proto). Progress goes to the terminal.
// Sections: tracking, gaits, transitions, zero_shot, interpolation, sampling, robustness
// (docs/report/README.md says what each runs). `--quick` is the CI test of the command.
#pragma once

#include <string>
#include <vector>

#include "proto/cli.h"

namespace morphd::app {

std::vector<cli::Verb> ReportVerbs();

// The report's sections in their order.
const std::vector<std::string>& ReportSections();

// One line of flags that sets every field that is set in `m` (nested messages as dotted
// names, e.g. --faults.loss 0.2), after "morphd <verb>": the command that reproduces a run
// made from that message.
std::string CommandLine(const std::string& verb, const google::protobuf::Message& m);

}  // namespace morphd::app
