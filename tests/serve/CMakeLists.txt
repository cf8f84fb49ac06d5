stealthcov_add_test(test_serve_protocol SOURCES test_protocol.cpp LIBS stealthcov_serve)
target_compile_definitions(test_serve_protocol PRIVATE STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
stealthcov_add_test(test_serve_live SOURCES test_live_server.cpp LIBS stealthcov_serve Boost::headers Threads::Threads)
target_compile_definitions(test_serve_live PRIVATE STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>")
add_dependencies(test_serve_live stealthcov)  # the kill test runs the program
stealthcov_add_test(test_serve_http_security SOURCES test_http_security.cpp LIBS stealthcov_serve Boost::headers Threads::Threads)
target_compile_definitions(test_serve_http_security PRIVATE STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
stealthcov_add_test(test_serve_replay SOURCES test_replay.cpp LIBS stealthcov_serve Boost::headers Threads::Threads)
target_compile_definitions(test_serve_replay PRIVATE STEALTHCOV_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                     STEALTHCOV_BINARY="$<TARGET_FILE:stealthcov>")
add_dependencies(test_serve_replay stealthcov)  # the command's errors run the program
stealthcov_add_test(test_serve_ros2_control SOURCES test_ros2_control.cpp LIBS stealthcov_serve)
