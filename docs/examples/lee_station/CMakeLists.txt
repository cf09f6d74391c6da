# The lee_station task of docs/writing-a-task.md, built out of tree against an installed Rheo:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<rheo prefix> && cmake --build build
#   <rheo prefix>/bin/rheo plugins --plugin-path build/plugins
cmake_minimum_required(VERSION 3.25)
project(lee_station LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Rheo 0.1 REQUIRED)  # rheo::api, rheo_add_plugin(), rheo_conformance()

rheo_add_plugin(lee_station SOURCES lee_station.cpp)  # -> build/plugins/librheo_lee_station.so

enable_testing()
rheo_conformance(lee_station)  # ctest: the installed rheo-conformance on this plugin
