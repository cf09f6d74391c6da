# Scene parser + validator fuzzing (libFuzzer). The target needs clang; when the main build uses
# another compiler, tests/fuzz/project is built with clang as an ExternalProject. The CTest entry
# fuzz.scene (label unit) runs it for RHEO_FUZZ_SECONDS (default 30) on scenes/*.toml and
# tests/fuzz/corpus as seeds.
set(RHEO_FUZZ_SECONDS 30 CACHE STRING "Seconds the fuzz.scene test runs the scene fuzzer")
find_program(RHEO_CLANGXX NAMES clang++ clang++-14 clang++-15 clang++-16)
if(NOT RHEO_CLANGXX)
  message(WARNING "Rheo: clang++ not found, so the scene fuzz target (tests/fuzz) is not built; "
                  "tools/install-deps.sh installs clang")
  return()
endif()

include(ExternalProject)
set(fuzz_build ${CMAKE_CURRENT_BINARY_DIR}/project)
ExternalProject_Add(rheo_fuzz_project
  SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/project
  BINARY_DIR ${fuzz_build}
  CMAKE_ARGS -DCMAKE_CXX_COMPILER=${RHEO_CLANGXX} -DCMAKE_BUILD_TYPE=RelWithDebInfo
             -DRHEO_SOURCE_DIR=${PROJECT_SOURCE_DIR}
  BUILD_ALWAYS ON  # its sources are the host's: let its own build decide what is stale
  INSTALL_COMMAND ""
  USES_TERMINAL_BUILD OFF)

add_test(NAME fuzz.scene
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz.sh $<TARGET_FILE:rheo> ${fuzz_build}/rheo-fuzz-scene
          ${CMAKE_CURRENT_BINARY_DIR}/work ${RHEO_FUZZ_SECONDS}
          ${PROJECT_SOURCE_DIR}/scenes ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
set_tests_properties(fuzz.scene PROPERTIES LABELS unit TIMEOUT 300)
