find_package(zstd REQUIRED)
find_package(ZLIB REQUIRED)

add_library(stealthcov_io STATIC
  config.cpp
  experiment.cpp
  report.cpp
  mcap_reader.cpp
  mcap_writer.cpp
  mission.cpp
  record_file.cpp
  scenario_runner.cpp
  step_benchmark.cpp
  step_io.cpp
  summarize.cpp
  svg_plot.cpp
)
target_include_directories(stealthcov_io PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_io PUBLIC stealthcov_sim stealthcov_recon stealthcov_operators yaml-cpp nlohmann_json::nlohmann_json PRIVATE TBB::tbb zstd::libzstd_shared ZLIB::ZLIB)
