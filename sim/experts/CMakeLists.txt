# The model-based expert gait controllers and the dataset collector (`morphd collect`).
# expert_model: the gait clock (with proto/leg_kinematics); experts: the controller on the World;
# collector: parallel expert episodes into a dataset file, and the `collect` verb.
morphd_library(expert_model
  SOURCES gait_clock.cc
  DEPS morphd::leg_kinematics morphd::proto Eigen3::Eigen
)
morphd_library(experts
  SOURCES expert_controller.cc
  DEPS morphd::expert_model morphd::eval morphd::proto Eigen3::Eigen
)
morphd_library(collector
  SOURCES collector.cc cli.cc
  DEPS morphd::experts morphd::eval morphd::eval_policy morphd::dataset morphd::sim_world
       Threads::Threads
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::collector)
