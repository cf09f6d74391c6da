add_executable(lbm_lattice_test lattice_test.cpp)
target_link_libraries(lbm_lattice_test PRIVATE rheo_lbm_common GTest::gtest_main)
target_compile_options(lbm_lattice_test PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(lbm_lattice_test PROPERTIES LABELS unit)
