# An out-of-tree Rheo plugin. Build it against an installed Rheo:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<rheo prefix> && cmake --build build
#   <rheo prefix>/bin/rheo plugins --plugin-path build/plugins
cmake_minimum_required(VERSION 3.25)
project(hold_heading LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Rheo 0.1 REQUIRED)  # rheo::api, rheo_add_plugin(), rheo_conformance()

rheo_add_plugin(hold_heading SOURCES hold_heading.cpp)  # -> build/plugins/librheo_hold_heading.so

enable_testing()
rheo_conformance(hold_heading)  # ctest: the installed rheo-conformance on this plugin
