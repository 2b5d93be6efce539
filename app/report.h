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

// report.md cut at its section headings ("## N. ..." at the start of a line outside code
// blocks, N = 1..7 in ReportSections() order): `head` is what comes before the first, and
// sections[N - 1] runs from its heading to the next one (or the end). `ok` is false when the
// text is not a morphd report (no "# MorphDLoco on morphd" title line).
struct ReportParts {
  bool ok = false;
  std::string head;
  std::vector<std::string> sections;  // ReportSections().size() entries, "" = absent
};
ReportParts SplitReport(const std::string& md);
// head + the present sections in order: SplitReport's inverse.
std::string JoinReport(const ReportParts& parts);

// One line of flags that sets every field that is set in `m` (nested messages as dotted
// names, e.g. --faults.loss 0.2), after "morphd <verb>": the command that reproduces a run
// made from that message.
std::string CommandLine(const std::string& verb, const google::protobuf::Message& m);

}  // namespace morphd::app
