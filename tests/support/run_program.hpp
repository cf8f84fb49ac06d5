#pragma once
// The program under test (STEALTHCOV_BINARY, defined by the test's target) run as a child process.
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace stealthcov::test_support {

// Runs `STEALTHCOV_BINARY arguments`, appends what it printed (stdout and stderr) to output and
// returns its exit status, -1 when it did not exit normally.
inline int run_program(const std::string& arguments, std::string& output) {
  FILE* pipe = popen((std::string(STEALTHCOV_BINARY) + " " + arguments + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace stealthcov::test_support
