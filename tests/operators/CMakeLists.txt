stealthcov_add_test(test_patch_operator SOURCES test_patch_operator.cpp LIBS stealthcov_operators)
stealthcov_add_test(test_patch_scoring SOURCES test_patch_scoring.cpp LIBS stealthcov_operators)
cmake_path(SET _operators_scene_dir NORMALIZE "${CMAKE_CURRENT_SOURCE_DIR}/../../configs/scenes")
target_compile_definitions(test_patch_scoring PRIVATE STEALTHCOV_SCENE_DIR="${_operators_scene_dir}")
