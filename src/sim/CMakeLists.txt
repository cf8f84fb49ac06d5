add_library(stealthcov_sim STATIC
  control_step.cpp
  operator_input.cpp
  simulation.cpp
)
target_include_directories(stealthcov_sim PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(stealthcov_sim PROPERTIES EXPORT_NAME sim)
add_library(stealthcov::sim ALIAS stealthcov_sim)
target_link_libraries(stealthcov_sim PUBLIC stealthcov_core)
