add_executable(lbm_lattice_test lattice_test.cpp)
target_link_libraries(lbm_lattice_test PRIVATE rheo_lbm_common GTest::gtest_main)
target_compile_options(lbm_lattice_test PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(lbm_lattice_test PROPERTIES LABELS unit)

add_executable(lbm_cpu_test lbm_cpu_test.cpp)
target_link_libraries(lbm_cpu_test PRIVATE rheo_lbm_cpu_core GTest::gtest_main)
target_compile_options(lbm_cpu_test PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(lbm_cpu_test PROPERTIES LABELS unit)

add_executable(lbm_cpu_validation_test validation_test.cpp)
target_link_libraries(lbm_cpu_validation_test PRIVATE rheo_lbm_cpu_core rheo_lbm_validation GTest::gtest_main)
target_compile_options(lbm_cpu_validation_test PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(lbm_cpu_validation_test PROPERTIES LABELS validation)

add_executable(lbm_cpu_long_test long_test.cpp)
target_link_libraries(lbm_cpu_long_test PRIVATE rheo_lbm_cpu_core rheo_lbm_validation GTest::gtest_main)
target_compile_options(lbm_cpu_long_test PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(lbm_cpu_long_test PROPERTIES LABELS long)
