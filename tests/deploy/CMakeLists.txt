# deploy/k8s: the rendered manifests agree with the server (ports, probes, headless Service).
# Only where kubectl (with kustomize) and python3 with PyYAML are installed: neither is a build
# or CI requirement.
find_program(MORPHD_KUBECTL kubectl)
find_package(Python3 COMPONENTS Interpreter QUIET)
set(_morphd_pyyaml 1)
if(Python3_Interpreter_FOUND)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import yaml" RESULT_VARIABLE _morphd_pyyaml
                  OUTPUT_QUIET ERROR_QUIET)
endif()
if(MORPHD_KUBECTL AND _morphd_pyyaml EQUAL 0)
  add_test(NAME deploy.k8s_render
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_k8s.py --kubectl ${MORPHD_KUBECTL}
            --dir ${PROJECT_SOURCE_DIR}/deploy/k8s --morphd $<TARGET_FILE:morphd>)
  set_tests_properties(deploy.k8s_render PROPERTIES PASS_REGULAR_EXPRESSION "k8s manifests ok")
  # The checker itself: an overlay that breaks four invariants must have each one named.
  add_test(NAME deploy.k8s_check_catches_breakage
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_k8s.py --kubectl ${MORPHD_KUBECTL}
            --dir ${CMAKE_CURRENT_SOURCE_DIR}/broken)
  set_tests_properties(deploy.k8s_check_catches_breakage PROPERTIES PASS_REGULAR_EXPRESSION
    "container port data 7811 != config udp_port 7801.*readinessProbe path /ready != /readyz.*not headless.*Service has no port named data")
else()
  message(STATUS "deploy/k8s checks off: needs kubectl (with kustomize) and python3-yaml")
endif()
