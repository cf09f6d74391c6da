# The host: scene loading + validation, plugin discovery and loading (rheo_host_core), the `rheo`
# executable, and the install rules (including the CMake package an out-of-tree plugin uses).
find_package(nlohmann_json 3.10 REQUIRED)

add_library(rheo_host_core STATIC
  src/plugin_loader.cpp
  src/scene_loader.cpp
  src/host_sections.cpp
  src/run_dir.cpp
  src/plugin_listing.cpp
)
target_include_directories(rheo_host_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(rheo_host_core PUBLIC rheo::api tomlplusplus::tomlplusplus PRIVATE nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_compile_options(rheo_host_core PRIVATE ${RHEO_WARNINGS})
# Where plugins live: the build tree (for executables of this build tree) and, relative to the
# executable, <prefix>/lib/rheo/plugins.
target_compile_definitions(rheo_host_core PRIVATE
  RHEO_BUILD_DIR="${CMAKE_BINARY_DIR}"
  RHEO_BUILD_PLUGIN_DIR="${RHEO_PLUGIN_BUILD_DIR}"
  RHEO_INSTALL_PLUGIN_RELDIR="${RHEO_PLUGIN_INSTALL_DIR}")

add_executable(rheo src/main.cpp)
target_link_libraries(rheo PRIVATE rheo_host_core CLI11::CLI11)
target_compile_options(rheo PRIVATE ${RHEO_WARNINGS})
target_compile_definitions(rheo PRIVATE RHEO_VERSION="${PROJECT_VERSION}")
set_target_properties(rheo PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# Plugins resolve the host's exported symbols (none today) and find each other only by name.
set_target_properties(rheo PROPERTIES ENABLE_EXPORTS OFF)

# The runner (environment loop, run modes, bench) is the runner engineer's static library.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/runner/CMakeLists.txt)
  add_subdirectory(src/runner)
endif()
# main.cpp references run_scene/bench_fluid weakly and says "not built" while they are missing,
# so the whole archive is linked (a weak reference alone pulls nothing out of an archive).
if(TARGET rheo_runner)
  target_link_libraries(rheo PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,rheo_runner>")
  target_compile_definitions(rheo PRIVATE RHEO_HAVE_RUNNER=1)
  message(STATUS "Rheo: runner library linked into rheo")
else()
  message(STATUS "Rheo: runner not present; `rheo run` will say so")
endif()

# ---- install: bin/rheo, the API headers, plugins (rheo_add_plugin), the CMake package ----
include(CMakePackageConfigHelpers)
install(TARGETS rheo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/rheo DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
set_target_properties(rheo_api PROPERTIES EXPORT_NAME api)
install(TARGETS rheo_api EXPORT RheoTargets)
set(RHEO_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/Rheo)
install(EXPORT RheoTargets NAMESPACE rheo:: DESTINATION ${RHEO_CMAKE_INSTALL_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/RheoConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/RheoConfig.cmake INSTALL_DESTINATION ${RHEO_CMAKE_INSTALL_DIR}
  PATH_VARS CMAKE_INSTALL_BINDIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/RheoConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/RheoConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/RheoConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/RheoPlugin.cmake DESTINATION ${RHEO_CMAKE_INSTALL_DIR})
