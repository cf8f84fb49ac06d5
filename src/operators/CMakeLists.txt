add_library(stealthcov_operators STATIC
  patch_operator.cpp
  patch_scoring.cpp
)
target_include_directories(stealthcov_operators PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_operators PUBLIC stealthcov_sim stealthcov_recon PRIVATE TBB::tbb)
