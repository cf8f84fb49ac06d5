add_executable(bench_step bench_step.cpp)
target_link_libraries(bench_step PRIVATE stealthcov_run benchmark::benchmark)
set_target_properties(bench_step PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
