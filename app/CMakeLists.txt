# The top floor: the `morphd` binary (verb registry and main), the demo, and the verbs that
# combine several floors: eval/plot (experts and policies on the simulator), loadgen and
# `bench server` (the load generator against an in-process server). Every other folder appends
# the library holding its own verbs to the global property MORPHD_CLI_LIBS
# (set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::x)); this folder links them all.
get_property(_cli_libs GLOBAL PROPERTY MORPHD_CLI_LIBS)
morphd_library(app
  SOURCES verbs.cc demo.cc drill.cc eval_cli.cc loadgen_cli.cc server_bench.cc server_bench_ladder.cc html.cc report.cc report_common.cc report_sections.cc report_figures.cc
  DEPS morphd::proto Eigen3::Eigen ${_cli_libs}
       morphd::server morphd::loadgen morphd::sim_world morphd::eval morphd::eval_policy
       morphd::experts morphd::farm
)
morphd_executable(morphd
  SOURCES main.cc
  DEPS morphd::app
)
# `morphd drill` starts morphd-server replicas from beside itself.
add_dependencies(morphd morphd-server)
