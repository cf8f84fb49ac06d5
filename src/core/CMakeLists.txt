add_library(stealthcov_core STATIC
  controller.cpp
  coverage.cpp
  grid.cpp
  reference_coverage.cpp
  importance.cpp
  safety.cpp
  sensing.cpp
  stealth.cpp
  swarm.cpp
)
target_include_directories(stealthcov_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_core PUBLIC stealthcov_qp Eigen3::Eigen)
