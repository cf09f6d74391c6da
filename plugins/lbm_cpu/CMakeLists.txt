# lbm_cpu: the CPU lattice-Boltzmann fluid, and the code it shares with lbm_cuda.

# Shared, non-kernel code of both fluid backends: parameters, schema, units and stability
# checks, boundary setup, VTK writer, summary line. Plus the header-only lattice math
# (include/rheo_lbm/lattice.hpp), which lbm_cuda includes unchanged.
add_library(rheo_lbm_common STATIC
  src/common/params.cpp
  src/common/vti.cpp)
target_include_directories(rheo_lbm_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rheo_lbm_common PUBLIC rheo::api)
set_target_properties(rheo_lbm_common PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rheo_lbm_common PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RHEO_WARNINGS}>)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/cpu/CMakeLists.txt)
  add_subdirectory(src/cpu)
endif()
add_subdirectory(validation)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/CMakeLists.txt)
  add_subdirectory(tests)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
