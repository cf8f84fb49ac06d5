stealthcov_add_test(test_recon_render SOURCES test_scene_render.cpp LIBS stealthcov_recon)
cmake_path(SET _recon_scene_dir NORMALIZE "${CMAKE_CURRENT_SOURCE_DIR}/../../configs/scenes")
target_compile_definitions(test_recon_render PRIVATE STEALTHCOV_SCENE_DIR="${_recon_scene_dir}")
stealthcov_add_test(test_recon_metrics SOURCES test_fusion_metrics.cpp LIBS stealthcov_recon)
