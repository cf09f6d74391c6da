cmake_minimum_required(VERSION 3.25)
project(rheo VERSION 0.1.0 DESCRIPTION "Fish-like robots in moving water: LBM + IBM + RL" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(RHEO_CUDA AUTO CACHE STRING "Build the CUDA fluid backend: AUTO (when nvcc is found), ON, OFF")
set_property(CACHE RHEO_CUDA PROPERTY STRINGS AUTO ON OFF)
set(RHEO_PLUGINS "lbm_cpu;lbm_cuda;ibm;fish_body;tasks;agents" CACHE STRING "Plugin folders to build")
option(RHEO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(RheoPlugin)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(OpenMP REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)

if(RHEO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# CUDA: AUTO enables it when nvcc is found.
set(RHEO_HAVE_CUDA OFF)
if(NOT RHEO_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90)  # sm_90 SASS + compute_90 PTX (H100/H200)
    endif()
    enable_language(CUDA)
    # CMake 3.25 knows nvcc's dialect flags only up to C++17; nvcc >= 12 accepts C++20, which the
    # API headers (std::span) need in .cu files that include them.
    if(NOT DEFINED CMAKE_CUDA20_STANDARD_COMPILE_OPTION AND CMAKE_CUDA_COMPILER_VERSION VERSION_GREATER_EQUAL 12.0)
      set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
      set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
    endif()
    find_package(CUDAToolkit REQUIRED)
    set(RHEO_HAVE_CUDA ON)
  elseif(RHEO_CUDA STREQUAL "ON")
    message(FATAL_ERROR "RHEO_CUDA=ON but no CUDA compiler (nvcc) was found")
  endif()
endif()
message(STATUS "Rheo: CUDA backend ${RHEO_HAVE_CUDA}")

# The plugin API: header-only, shared by the host and every plugin.
add_library(rheo_api INTERFACE)
add_library(rheo::api ALIAS rheo_api)
target_include_directories(rheo_api INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/host/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rheo_api INTERFACE Eigen3::Eigen Boost::headers)
target_compile_definitions(rheo_api INTERFACE BOOST_DLL_USE_STD_FS)
target_compile_features(rheo_api INTERFACE cxx_std_20)

# Warnings for Rheo's own C++ (not for nvcc device code).
set(RHEO_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

enable_testing()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/host/CMakeLists.txt)
  add_subdirectory(host)
endif()
foreach(p IN LISTS RHEO_PLUGINS)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/plugins/${p}/CMakeLists.txt)
    add_subdirectory(plugins/${p})
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/CMakeLists.txt)
  add_subdirectory(tests)
endif()
