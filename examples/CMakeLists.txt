# The numbered examples. Built inside the project (add_subdirectory) or on their own against an
# installed package:  cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=PREFIX
cmake_minimum_required(VERSION 3.25)
project(stealthcov_examples LANGUAGES CXX)
if(NOT TARGET stealthcov::sim)
  find_package(stealthcov 0.1 CONFIG REQUIRED)
endif()

foreach(example IN ITEMS 01_one_step 02_circle 03_custom_operator)
  add_executable(example_${example} ${example}.cpp)
  target_compile_features(example_${example} PRIVATE cxx_std_20)
  target_link_libraries(example_${example} PRIVATE stealthcov::sim)
endforeach()
if(STEALTHCOV_BUILD_TESTS)  # inside the project: each example runs as a test (E-circle shortened to 30 s)
  add_test(NAME example.01_one_step COMMAND example_01_one_step)
  add_test(NAME example.02_circle COMMAND example_02_circle 30)
  add_test(NAME example.03_custom_operator COMMAND example_03_custom_operator)
endif()
