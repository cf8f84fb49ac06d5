stealthcov_add_test(test_svg_plot SOURCES test_svg_plot.cpp LIBS stealthcov_io)
stealthcov_add_test(test_config SOURCES test_config.cpp LIBS stealthcov_io)
target_compile_definitions(test_config PRIVATE STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
stealthcov_add_test(test_step SOURCES test_step.cpp LIBS stealthcov_io)
stealthcov_add_test(test_record_file SOURCES test_record_file.cpp LIBS stealthcov_io)
stealthcov_add_test(test_cli SOURCES test_cli.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(test_cli PRIVATE STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>"
                                            STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_cli stealthcov)
# One process for the whole suite: its tests share the one reduced experiment it runs first.
add_executable(test_experiment test_experiment.cpp)
target_link_libraries(test_experiment PRIVATE nlohmann_json::nlohmann_json GTest::gtest_main)
add_test(NAME ReducedPaperRoom COMMAND test_experiment)
set_tests_properties(ReducedPaperRoom PROPERTIES TIMEOUT 600)
target_compile_definitions(test_experiment PRIVATE STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>"
                                                   STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_experiment stealthcov)
stealthcov_add_test(test_mcap SOURCES test_mcap.cpp LIBS stealthcov_io)
