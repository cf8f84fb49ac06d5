find_package(Eigen3 3.4 REQUIRED NO_MODULE GLOBAL)

add_library(stealthcov_qp STATIC
  goldfarb_idnani.cpp
  kkt.cpp
  qp_problem.cpp
)
target_include_directories(stealthcov_qp PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(stealthcov_qp PROPERTIES EXPORT_NAME qp)
add_library(stealthcov::qp ALIAS stealthcov_qp)
target_link_libraries(stealthcov_qp PUBLIC Eigen3::Eigen)
