# libFuzzer targets, one per parser at the program's boundary (scripts/fuzz.sh builds and runs
# them). The code they reach is built with -fsanitize=fuzzer-no-link (top CMakeLists.txt).
function(stealthcov_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

stealthcov_add_fuzzer(fuzz_config LIBS stealthcov_io)
stealthcov_add_fuzzer(fuzz_step LIBS stealthcov_io)
# The server's decoders are pure: built from their own sources (and the live channels' table they
# name channels by), without the server and the layers below it.
set(serve_src ${PROJECT_SOURCE_DIR}/src/serve)
stealthcov_add_fuzzer(fuzz_client_message
  SOURCES ${serve_src}/client_messages.cpp ${serve_src}/protocol.cpp ${PROJECT_SOURCE_DIR}/src/io/live_channels.cpp
  LIBS Eigen3::Eigen nlohmann_json::nlohmann_json)
stealthcov_add_fuzzer(fuzz_http_path SOURCES ${serve_src}/http_path.cpp)
foreach(target fuzz_client_message fuzz_http_path)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/include)
endforeach()
target_compile_definitions(fuzz_http_path PRIVATE STEALTHCOV_WEB_ROOT="${PROJECT_SOURCE_DIR}/web")
# Relative files named by a fuzzed config (scenes, replays) resolve against the shipped configs.
foreach(target fuzz_config fuzz_step)
  target_compile_definitions(${target} PRIVATE STEALTHCOV_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs")
endforeach()
