# The Python module `stealthcov` (pybind11 and NumPy from Debian: pybind11-dev, python3-numpy).
# It is built for Debian's own interpreter, whose NumPy and pytest scripts/install_deps.sh installs,
# not for whichever python3 comes first on PATH; pass -DPython3_EXECUTABLE=... to choose another.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.10 CONFIG REQUIRED)

pybind11_add_module(stealthcov_python stealthcov_python.cpp)
set_target_properties(stealthcov_python PROPERTIES OUTPUT_NAME stealthcov LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(stealthcov_python PRIVATE stealthcov_run)
# The static libraries go into a shared module.
set_target_properties(stealthcov_qp stealthcov_core stealthcov_sim stealthcov_recon stealthcov_operators stealthcov_io
                      stealthcov_run stealthcov_config_reader
                      PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Debian's layout: P/lib/python3/dist-packages.
install(TARGETS stealthcov_python LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)

if(STEALTHCOV_BUILD_TESTS)
  add_test(NAME python.module COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python.module PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;STEALTHCOV_BINARY=$<TARGET_FILE:stealthcov>;STEALTHCOV_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
