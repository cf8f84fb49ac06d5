# GLOBAL: Open3D's link options name Open3D::Open3D, so every directory that links this library
# must see the imported targets.
find_package(TBB REQUIRED GLOBAL)
find_package(embree 3 REQUIRED GLOBAL)
find_package(Open3D REQUIRED GLOBAL)
# The scene files and the metrics' JSON; io uses them too.
find_package(yaml-cpp REQUIRED GLOBAL)
find_package(nlohmann_json 3.11 REQUIRED GLOBAL)
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d GLOBAL)

add_library(stealthcov_recon STATIC
  camera.cpp
  depth_noise.cpp
  fusion.cpp
  mesh_io.cpp
  metrics.cpp
  renderer.cpp
  scene.cpp
  scene_config.cpp
  session.cpp
  stereo.cpp
  stereo_image.cpp
  stereo_keyframes.cpp
  stereo_matching.cpp
  stereo_pairs.cpp
  stereo_incidence.cpp
  stereo_prior.cpp
  texture.cpp
)
target_include_directories(stealthcov_recon PUBLIC ${PROJECT_SOURCE_DIR}/include)
# Only Eigen and (session.hpp) the core types appear in the public headers.
target_link_libraries(stealthcov_recon
  PUBLIC Eigen3::Eigen stealthcov_core
  PRIVATE stealthcov_config_reader embree Open3D::Open3D TBB::tbb opencv_core opencv_imgproc opencv_calib3d
)
# metrics.hpp declares to_json(nlohmann::json&, ...) through <nlohmann/json_fwd.hpp>.
target_link_libraries(stealthcov_recon PUBLIC nlohmann_json::nlohmann_json)
