// `morphd demo`: the end-to-end path on the shipped defaults, stage by stage, saying plainly
// what each stage ran and what it measured.
#pragma once

#include <string>
#include <vector>

namespace morphd::app {

int RunDemo(const std::vector<std::string>& args);

}  // namespace morphd::app
