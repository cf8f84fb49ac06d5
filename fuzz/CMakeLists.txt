# libFuzzer targets, one per parser at the program's boundary (scripts/fuzz.sh builds and runs
# them). The libraries they link are built with -fsanitize=fuzzer-no-link (top CMakeLists.txt).
function(stealthcov_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

stealthcov_add_fuzzer(fuzz_config LIBS stealthcov_io)
stealthcov_add_fuzzer(fuzz_step LIBS stealthcov_io)
stealthcov_add_fuzzer(fuzz_client_message LIBS stealthcov_serve)
stealthcov_add_fuzzer(fuzz_http_path LIBS stealthcov_serve)
target_compile_definitions(fuzz_http_path PRIVATE STEALTHCOV_WEB_ROOT="${PROJECT_SOURCE_DIR}/web")
# Relative files named by a fuzzed config (scenes, replays) resolve against the shipped configs.
target_compile_definitions(fuzz_config PRIVATE STEALTHCOV_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs")
target_compile_definitions(fuzz_step PRIVATE STEALTHCOV_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs")
