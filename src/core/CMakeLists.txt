find_package(TBB REQUIRED GLOBAL)

add_library(stealthcov_core STATIC
  controller.cpp
  coverage.cpp
  grid.cpp
  reference_coverage.cpp
  importance.cpp
  importance_map.cpp
  safety.cpp
  sensing.cpp
  stealth.cpp
  swarm.cpp
)
target_include_directories(stealthcov_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(stealthcov_core PROPERTIES EXPORT_NAME core)
add_library(stealthcov::core ALIAS stealthcov_core)
target_link_libraries(stealthcov_core PUBLIC stealthcov_qp Eigen3::Eigen PRIVATE TBB::tbb)
# The coverage pass is vectorised by the compiler (one clone per x86-64 level, chosen at load
# time) and may contract multiply-adds. No flag here reorders sums or assumes finite values
# (fast_exp's rounding trick depends on that).
set_source_files_properties(coverage.cpp PROPERTIES COMPILE_OPTIONS
  "-O3;-fno-math-errno;-fno-trapping-math;-ffp-contract=fast")
