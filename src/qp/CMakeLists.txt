add_library(stealthcov_qp STATIC
  goldfarb_idnani.cpp
  kkt.cpp
  qp_problem.cpp
)
target_include_directories(stealthcov_qp PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_qp PUBLIC Eigen3::Eigen)
