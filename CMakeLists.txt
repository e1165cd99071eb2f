cmake_minimum_required(VERSION 3.22)
project(conesight VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CONESIGHT_ENABLE_TESTS "Build the unit tests" ON)
option(CONESIGHT_ENABLE_BENCHMARKS "Build the benchmarks" ON)
option(CONESIGHT_ENABLE_SANITIZERS "Build with AddressSanitizer and UBSan" OFF)
option(CONESIGHT_WARNINGS_AS_ERRORS "Treat warnings as errors" OFF)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(warnings)
include(sanitizers)
include(conesight_component)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d dnn)
# libtorch (Debian libtorch-dev): training and native inference of the networks.
find_package(Torch REQUIRED)
# tcmalloc: glibc malloc hands libtorch's large buffers back to the kernel on every free and
# makes inference 2-4x slower and erratic. Linked into the executables (not the library, so
# that users choose their allocator), and left out of sanitizer builds, which bring their own.
find_library(TCMALLOC_LIBRARY NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)
if(NOT TCMALLOC_LIBRARY)
  message(FATAL_ERROR "libtcmalloc_minimal not found: run scripts/setup.sh")
endif()
set(CONESIGHT_MALLOC "")
if(NOT CONESIGHT_ENABLE_SANITIZERS)
  set(CONESIGHT_MALLOC ${TCMALLOC_LIBRARY})
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

configure_file(include/conesight/core/version.h.in
  ${PROJECT_BINARY_DIR}/generated/conesight/core/version.h @ONLY)

if(CONESIGHT_ENABLE_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(src/core)
add_subdirectory(src/sim)
add_subdirectory(src/io)
add_subdirectory(src/sync)
add_subdirectory(src/mono)
add_subdirectory(src/stereo)
add_subdirectory(src/keypoints)
add_subdirectory(src/detect)
add_subdirectory(src/eval)
add_subdirectory(src/train)
add_subdirectory(src/pipeline)
add_subdirectory(apps/conesight)

if(CONESIGHT_ENABLE_TESTS)
  add_subdirectory(tests)
endif()
if(CONESIGHT_ENABLE_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
