# Evaluation: the metrics (pure, on per-tick logs), SVG plots, the controller-agnostic episode
# runner on the simulated World, the evaluation table, and the `morphd eval` / `morphd plot` verbs.
morphd_library(eval_metrics
  SOURCES metrics.cc plot.cc
  DEPS morphd::proto Eigen3::Eigen
)
if(TARGET morphd_sim_world)
  morphd_library(eval
    SOURCES runner.cc table.cc
    DEPS morphd::eval_metrics morphd::sim_world morphd::proto Eigen3::Eigen Threads::Threads
  )
  # The learned policy as a controller (models/ inference only, never the trainer).
  morphd_library(eval_policy
    SOURCES policy_controller.cc
    DEPS morphd::eval morphd::models morphd::proto
  )
  morphd_library(eval_cli
    SOURCES cli.cc
    DEPS morphd::eval morphd::eval_policy morphd::experts morphd::proto
  )
  set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::eval_cli)
endif()
