# `cmake --install build --prefix P`: the controller libraries (qp, core, sim), their headers with
# the umbrella header stealthcov/stealthcov.hpp, the CMake package
# (find_package(stealthcov CONFIG) + target_link_libraries(app stealthcov::core)) and the program.
include(CMakePackageConfigHelpers)
set(stealthcov_package_dir ${CMAKE_INSTALL_LIBDIR}/cmake/stealthcov)

install(TARGETS stealthcov_qp stealthcov_core stealthcov_sim EXPORT stealthcov_targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/stealthcov/qp include/stealthcov/core include/stealthcov/sim
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/stealthcov)
install(FILES include/stealthcov/fwd.hpp include/stealthcov/stealthcov.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/stealthcov)
install(EXPORT stealthcov_targets NAMESPACE stealthcov:: DESTINATION ${stealthcov_package_dir})

configure_package_config_file(cmake/stealthcovConfig.cmake.in ${PROJECT_BINARY_DIR}/stealthcovConfig.cmake
                              INSTALL_DESTINATION ${stealthcov_package_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/stealthcovConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/stealthcovConfig.cmake ${PROJECT_BINARY_DIR}/stealthcovConfigVersion.cmake
        DESTINATION ${stealthcov_package_dir})

if(TARGET stealthcov)
  install(TARGETS stealthcov RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
