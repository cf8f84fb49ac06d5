find_package(zstd REQUIRED)
find_package(ZLIB REQUIRED)

# The one reader of configuration files; below recon, whose scene files it reads too.
add_library(stealthcov_config_reader STATIC config_reader.cpp)
target_include_directories(stealthcov_config_reader PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_config_reader PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE yaml-cpp)

# File formats: the scenario configuration, the step JSON, CSV/JSON records, MCAP, SVG figures.
add_library(stealthcov_io STATIC
  config.cpp
  glb.cpp
  live_channels.cpp
  live_frames.cpp
  mcap_reader.cpp
  mcap_writer.cpp
  record_file.cpp
  step_io.cpp
  svg_plot.cpp
)
target_include_directories(stealthcov_io PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_io PUBLIC stealthcov_config_reader stealthcov_sim stealthcov_recon stealthcov_operators yaml-cpp nlohmann_json::nlohmann_json PRIVATE zstd::libzstd_shared ZLIB::ZLIB)
