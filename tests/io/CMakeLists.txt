stealthcov_add_test(test_svg_plot SOURCES test_svg_plot.cpp LIBS stealthcov_io)
stealthcov_add_test(test_config SOURCES test_config.cpp LIBS stealthcov_io)
stealthcov_add_test(test_step SOURCES test_step.cpp LIBS stealthcov_io)
stealthcov_add_test(test_cli SOURCES test_cli.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(test_cli PRIVATE STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>"
                                            STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_cli stealthcov)
