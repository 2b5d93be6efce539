# Evaluation: the metrics (pure, on per-tick logs), SVG plots, the controller-agnostic episode
# runner on the simulated World, the evaluation table, and the learned policy as a controller.
# The `morphd eval` / `morphd plot` verbs, which pick experts or policies, live in app/.
morphd_library(eval_metrics
  SOURCES metrics.cc plot.cc
  DEPS morphd::proto Eigen3::Eigen
)
morphd_library(eval
  SOURCES runner.cc table.cc labelled_execution.cc
  DEPS morphd::eval_metrics morphd::sim_world morphd::proto Eigen3::Eigen Threads::Threads
)
# The learned policy as a controller (models/ inference only, never the trainer).
morphd_library(eval_policy
  SOURCES policy_controller.cc
  DEPS morphd::eval morphd::models morphd::proto
)
