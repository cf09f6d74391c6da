# The out-of-tree plugin of docs/writing-a-plugin.md: install this build into a temporary prefix,
# build docs/examples/hold_heading against it with find_package(Rheo), load it by name with
# --plugin-path and pass rheo-conformance on it (label unit).
add_test(NAME out_of_tree.hold_heading
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_out_of_tree.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}/docs/examples/hold_heading
          ${CMAKE_CXX_COMPILER} ${CMAKE_MAKE_PROGRAM} ${CMAKE_GENERATOR})
set_tests_properties(out_of_tree.hold_heading PROPERTIES LABELS unit TIMEOUT 600 ENVIRONMENT OPENBLAS_NUM_THREADS=1)
