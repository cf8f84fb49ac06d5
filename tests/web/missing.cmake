# Stands in for a web test when CMake found no `node`: fails, naming what to install.
message(FATAL_ERROR "web tests need ${MISSING}, which CMake did not find: run scripts/install_deps.sh and configure again")
