# rheo-conformance: one GoogleTest suite per plugin kind, parameterised by plugin name; one CTest
# entry conformance.<name> (label conformance) per plugin the tree builds (rheo_conformance()).
add_executable(rheo-conformance main.cpp common.cpp kit.cpp fluid.cpp body.cpp task.cpp agent.cpp coupler.cpp)
target_link_libraries(rheo-conformance PRIVATE rheo_host_core GTest::gtest)
target_compile_options(rheo-conformance PRIVATE ${RHEO_WARNINGS})
set_target_properties(rheo-conformance PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(TARGET rheo_runner)
  # Tasks that need a body run in the runner's Environment.
  target_link_libraries(rheo-conformance PRIVATE rheo_runner)
  target_compile_definitions(rheo-conformance PRIVATE RHEO_HAVE_RUNNER=1)
endif()
install(TARGETS rheo-conformance RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

get_property(names GLOBAL PROPERTY RHEO_PLUGIN_NAMES)
list(REMOVE_DUPLICATES names)
foreach(name IN LISTS names)
  add_test(NAME conformance.${name} COMMAND rheo-conformance --plugin ${name})
  set_tests_properties(conformance.${name} PROPERTIES LABELS conformance ENVIRONMENT OPENBLAS_NUM_THREADS=1)
endforeach()
