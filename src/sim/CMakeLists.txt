add_library(stealthcov_sim STATIC
  operator_input.cpp
  simulation.cpp
)
target_include_directories(stealthcov_sim PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_sim PUBLIC stealthcov_core)
