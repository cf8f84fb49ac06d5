# mcap.independent_reader: Foxglove's own MCAP library (@mcap/core, from tests/mcap/node_modules,
# installed by scripts/install_deps.sh) reads the files our writer makes, a real run's recording too.
add_executable(mcap_write_sample write_sample.cpp)
target_link_libraries(mcap_write_sample PRIVATE stealthcov_io)
if(STEALTHCOV_NODE)
  add_test(NAME mcap.independent_reader COMMAND ${STEALTHCOV_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/independent_reader.mjs)
  set_tests_properties(mcap.independent_reader PROPERTIES TIMEOUT 120
                       ENVIRONMENT "MCAP_WRITE_SAMPLE=$<TARGET_FILE:mcap_write_sample>;STEALTHCOV_BINARY=$<TARGET_FILE:stealthcov>;STEALTHCOV_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  add_dependencies(mcap_write_sample stealthcov)  # the recording test runs the program
else()
  add_test(NAME mcap.independent_reader COMMAND ${CMAKE_COMMAND} -DMISSING=node -P ${PROJECT_SOURCE_DIR}/tests/web/missing.cmake)
endif()
