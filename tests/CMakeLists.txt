include(GoogleTest)

# stealthcov_add_test(NAME SOURCES... LIBS libs...): one GoogleTest executable registered with CTest.
function(stealthcov_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(qp)
add_subdirectory(core)
add_subdirectory(sim)
if(TARGET stealthcov)  # the rest needs the whole program
  add_subdirectory(io)
  add_subdirectory(run)
  add_subdirectory(recon)
  add_subdirectory(serve)
  add_subdirectory(operators)
  add_subdirectory(web)
  add_subdirectory(mcap)
endif()
