# One process per fixture: its tests share the one reduced experiment it runs first, once in one
# process and once cell by cell (ReducedConditions: the same with two reconstruction conditions).
add_executable(test_experiment test_experiment.cpp)
target_link_libraries(test_experiment PRIVATE nlohmann_json::nlohmann_json GTest::gtest_main)
add_test(NAME ReducedPaperRoom COMMAND test_experiment --gtest_filter=ReducedPaperRoom.*)
add_test(NAME ReducedConditions COMMAND test_experiment --gtest_filter=ReducedConditions.*)
set_tests_properties(ReducedPaperRoom ReducedConditions PROPERTIES TIMEOUT 900)
target_compile_definitions(test_experiment PRIVATE STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>"
                                                   STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_experiment stealthcov)
# recording.mcap of real runs, read with io's reader.
stealthcov_add_test(test_recording SOURCES test_recording.cpp LIBS stealthcov_io)
target_compile_definitions(test_recording PRIVATE STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>"
                                                  STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_recording stealthcov)
# run_mission's hooks, on a short live_small mission.
stealthcov_add_test(test_mission_loop SOURCES test_mission_loop.cpp LIBS stealthcov_run)
target_compile_definitions(test_mission_loop PRIVATE STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
