# rheo_add_plugin(<name> SOURCES <files...> [LIBRARIES <targets...>])
#
# Builds the shared-library plugin `librheo_<name>.so` into <build>/plugins (the host finds it
# there), with hidden visibility, linked against the plugin API. Installed to
# <prefix>/lib/rheo/plugins. The target is named rheo_plugin_<name>.
set(RHEO_PLUGIN_BUILD_DIR ${CMAKE_BINARY_DIR}/plugins CACHE INTERNAL "")
set(RHEO_PLUGIN_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/rheo/plugins CACHE INTERNAL "")

function(rheo_add_plugin name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBRARIES" ${ARGN})
  set(target rheo_plugin_${name})
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE rheo::api ${ARG_LIBRARIES})
  set_target_properties(${target} PROPERTIES
    OUTPUT_NAME rheo_${name}
    PREFIX lib
    CXX_VISIBILITY_PRESET hidden
    CUDA_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${RHEO_PLUGIN_BUILD_DIR})
  if(RHEO_WARNINGS)
    target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RHEO_WARNINGS}>)
  endif()
  # A missing symbol fails at link time, not at load time.
  target_link_options(${target} PRIVATE -Wl,--no-undefined)
  install(TARGETS ${target} LIBRARY DESTINATION ${RHEO_PLUGIN_INSTALL_DIR})
endfunction()

# rheo_conformance(<plugin names...>)
#
# Registers plugins for the conformance suite. In the Rheo tree the names are collected in the
# global property RHEO_PLUGIN_NAMES and tests/ adds one CTest entry `conformance.<name>` each
# (label `conformance`). Out of tree (find_package(Rheo)) the entries are added here directly,
# running the installed rheo-conformance on this build's plugins/ folder.
function(rheo_conformance)
  if(RHEO_CONFORMANCE_EXECUTABLE)
    foreach(name IN LISTS ARGN)
      add_test(NAME conformance.${name}
               COMMAND ${RHEO_CONFORMANCE_EXECUTABLE} --plugin ${name}
                       --plugin-path ${RHEO_PLUGIN_BUILD_DIR})
      set_tests_properties(conformance.${name} PROPERTIES LABELS conformance)
    endforeach()
  else()
    set_property(GLOBAL APPEND PROPERTY RHEO_PLUGIN_NAMES ${ARGN})
  endif()
endfunction()
