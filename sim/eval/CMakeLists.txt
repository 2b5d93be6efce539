# Evaluation: the metrics (pure, on per-tick logs), the controller-agnostic episode runner on the
# simulated World, SVG plots, and the `morphd eval` / `morphd plot` verbs.
morphd_library(eval_metrics
  SOURCES metrics.cc
  DEPS morphd::proto Eigen3::Eigen
)
if(TARGET morphd_sim_world)
  morphd_library(eval
    SOURCES runner.cc
    DEPS morphd::eval_metrics morphd::sim_world morphd::proto Eigen3::Eigen
  )
endif()
