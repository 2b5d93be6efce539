# The simulated world and everything that runs on it: Simbody robots and terrains (world/), the
# expert controllers and the dataset collector (experts/), evaluation (eval/), the farm of
# simulated robots through the real daemon (farm/) and simulated robots behind their real
# wires (bridge/). Each sub-folder defines its libraries and appends the library holding its
# verbs to MORPHD_CLI_LIBS; the `morphd` binary itself lives in app/.
foreach(sub world eval experts farm bridge)
  add_subdirectory(${sub})
endforeach()
