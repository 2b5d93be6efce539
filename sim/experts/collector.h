// The dataset collector behind `morphd collect`: runs expert episodes in parallel worker threads
// (one World and one ExpertController per worker) with randomised robot, gait, single-axis
// velocity command, terrain (flat or an uphill slope) and domain randomisation, and writes every
// tick as a dataset::Sample (proto/dataset_file.h). Targets are per (robot, gait) so a dataset is
// even over gaits; an existing file is appended to and only what is missing is collected.
// Thread-safety: Collect() is called from one thread; it owns its workers.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "proto/expert.pb.h"

namespace morphd::experts {

struct CollectStats {
  uint64_t samples = 0;          // written by this run
  uint64_t episodes = 0;         // finished episodes
  uint64_t falls = 0;            // episodes that ended in a fall
  uint64_t existing = 0;         // samples already in the file
  double wall_s = 0;             // s
  double samples_per_s = 0;
  std::map<std::string, uint64_t> per_cell;  // "go1/trot" -> samples in the file at the end
};

// Progress callback: samples done (this run), samples wanted (this run), elapsed s.
using ProgressFn = std::function<void(uint64_t, uint64_t, double)>;

// Collects into config.out(). Throws ConfigError for unknown robots/gaits or bad ranges, and
// dataset::DatasetError for an unusable file.
CollectStats Collect(const proto::CollectConfig& config, const ProgressFn& progress = {});

}  // namespace morphd::experts
