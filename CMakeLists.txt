cmake_minimum_required(VERSION 3.25)
project(stealthcov VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The controller library (qp, core, sim) needs Eigen and oneTBB only; everything above it is optional.
option(STEALTHCOV_WITH_RECON "Reconstruction (Open3D, Embree), operator models, the run layer and the stealthcov program" ON)
option(STEALTHCOV_WITH_SERVE "The live server (Boost.Beast); needs STEALTHCOV_WITH_RECON" ON)
option(STEALTHCOV_WITH_PYTHON "The Python module (pybind11, NumPy); needs STEALTHCOV_WITH_RECON" ON)
option(STEALTHCOV_BUILD_TESTS "Build the GoogleTest suite" ON)
option(STEALTHCOV_BUILD_BENCHMARKS "Build the Google Benchmark programs (needs STEALTHCOV_WITH_RECON)" ON)
option(STEALTHCOV_BUILD_EXAMPLES "Build the numbered examples in examples/" ON)
option(STEALTHCOV_BUILD_FUZZERS "Build the libFuzzer targets of fuzz/ (clang only)" OFF)
set(STEALTHCOV_SANITIZE "" CACHE STRING "Sanitizers every target is built with, e.g. address,undefined")
if(STEALTHCOV_WITH_SERVE AND NOT STEALTHCOV_WITH_RECON)
  message(FATAL_ERROR "STEALTHCOV_WITH_SERVE needs STEALTHCOV_WITH_RECON (the live server runs whole missions)")
endif()

include(GNUInstallDirs)
if(STEALTHCOV_BUILD_TESTS)
  enable_testing()  # before any directory that adds tests (python/, examples/, tests/)
endif()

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

# One library per layer; each links only layers below it:
# apps → serve → io → operators → {recon, sim} → core → qp. Each finds its own dependencies.
add_subdirectory(src/qp)
add_subdirectory(src/core)
add_subdirectory(src/sim)
if(STEALTHCOV_WITH_RECON)
  add_subdirectory(src/recon)
  add_subdirectory(src/operators)
  add_subdirectory(src/io)
  add_subdirectory(src/run)
  if(STEALTHCOV_WITH_SERVE)
    add_subdirectory(src/serve)
    # The program offers every command, `serve` included.
    add_subdirectory(apps/stealthcov)
  endif()
  if(STEALTHCOV_WITH_PYTHON)
    add_subdirectory(python)
  endif()
endif()

if(STEALTHCOV_BUILD_TESTS)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(STEALTHCOV_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

if(STEALTHCOV_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

if(STEALTHCOV_BUILD_BENCHMARKS AND TARGET stealthcov)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
  add_subdirectory(bench/recon)
endif()

include(cmake/install.cmake)
