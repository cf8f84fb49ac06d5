find_package(CLI11 REQUIRED)

add_executable(stealthcov main.cpp)
target_link_libraries(stealthcov PRIVATE stealthcov_run stealthcov_serve CLI11::CLI11)
set_target_properties(stealthcov PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
