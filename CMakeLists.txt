cmake_minimum_required(VERSION 3.25)
project(stealthcov VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(STEALTHCOV_BUILD_TESTS "Build the GoogleTest suite" ON)
option(STEALTHCOV_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(STEALTHCOV_BUILD_FUZZERS "Build the libFuzzer targets of fuzz/ (clang only)" OFF)
set(STEALTHCOV_SANITIZE "" CACHE STRING "Sanitizers every target is built with, e.g. address,undefined")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(Boost 1.74 REQUIRED)

# Designated initialisers that leave members at their defaults are intended.
add_compile_options(-Wall -Wextra -Wpedantic -Wno-missing-field-initializers)

# scripts/sanitize.sh and scripts/fuzz.sh: every finding stops the program.
if(STEALTHCOV_SANITIZE)
  add_compile_options(-fsanitize=${STEALTHCOV_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${STEALTHCOV_SANITIZE})
endif()
if(STEALTHCOV_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "STEALTHCOV_BUILD_FUZZERS needs clang (libFuzzer), e.g. CXX=clang++-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# One library per layer; each layer links only the ones below it.
add_subdirectory(src/qp)
add_subdirectory(src/core)
add_subdirectory(src/sim)
add_subdirectory(src/io)
add_subdirectory(src/serve)
add_subdirectory(src/recon)
add_subdirectory(src/operators)
add_subdirectory(apps/stealthcov)

if(STEALTHCOV_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(STEALTHCOV_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

if(STEALTHCOV_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
  add_subdirectory(bench/recon)
endif()
