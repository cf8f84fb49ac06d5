// The live server's HTTP and WebSocket security (issue 10): the path resolver and the Host/Origin
// rules as pure functions, then the same against a running server on 127.0.0.1, and a server that
// survives every kind of hostile client.
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stealthcov/serve/http_access.hpp"
#include "stealthcov/serve/http_path.hpp"

namespace stealthcov::serve {
namespace {

std::filesystem::path temporary_directory(const std::string& stem) {
  std::random_device device;
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / (stem + "-" + std::to_string(device()));
  std::filesystem::create_directories(path);
  return path;
}

// A web root with index.html, js/main.js and js/index.html, next to a secret file outside it.
class WebRoot : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = temporary_directory("stealthcov-web-path");
    root_ = base_ / "web";
    std::filesystem::create_directories(root_ / "js");
    std::ofstream(root_ / "index.html") << "page";
    std::ofstream(root_ / "js" / "main.js") << "script";
    std::ofstream(root_ / "js" / "index.html") << "js page";
    std::ofstream(base_ / "secret.txt") << "secret";
    std::filesystem::create_directories(base_ / "webx");
    std::ofstream(base_ / "webx" / "index.html") << "sibling";
  }
  void TearDown() override { std::filesystem::remove_all(base_); }

  int status(std::string_view target) const { return resolve_web_path(root_, target).status; }

  std::filesystem::path base_, root_;
};

TEST_F(WebRoot, ServesFilesInsideTheRoot) {
  const std::filesystem::path root = std::filesystem::canonical(root_);
  EXPECT_EQ(resolve_web_path(root_, "/").file, root / "index.html");  // the default document
  EXPECT_EQ(resolve_web_path(root_, "/index.html").file, root / "index.html");
  EXPECT_EQ(resolve_web_path(root_, "/js/main.js?v=3&token=x").file, root / "js" / "main.js");
  EXPECT_EQ(resolve_web_path(root_, "/js/").file, root / "js" / "index.html");
  EXPECT_EQ(resolve_web_path(root_, "/js/m%61in.js").file, root / "js" / "main.js");  // decoded once
  EXPECT_EQ(status("/js/main.js"), 200);
  EXPECT_EQ(status("/missing.js"), 404);
  EXPECT_EQ(status("/js"), 404);  // a folder is no file
  EXPECT_EQ(resolve_web_path(base_ / "absent", "/index.html").status, 404);
}

// Every hostile target is refused with the status that fits; none resolves to a file.
TEST_F(WebRoot, RefusesHostilePaths) {
  const std::string long_segment = "/" + std::string(256, 'a');
  const std::string long_target = "/" + std::string(5000, 'a');
  std::string deep_target;  // under both limits, so only not found
  for (int k = 0; k < 7; ++k) deep_target += "/" + std::string(kMaxSegmentBytes, 'a');
  const std::vector<std::pair<std::string, int>> hostile{
      {"//etc/passwd", 400},
      {"/%2fetc%2fpasswd", 403},
      {"/%2Fetc%2Fpasswd", 403},
      {"//proc/self/cmdline", 400},
      {"/..%2f..%2fetc/passwd", 403},
      {"/../secret.txt", 403},
      {"/js/../../secret.txt", 403},
      {"/%2e%2e/secret.txt", 403},
      {"/%2E%2E/secret.txt", 403},
      {"/js/%2e%2e/%2e%2e/etc/passwd", 403},
      {"/%252e%252e/secret.txt", 404},  // double-encoded: decoded once, a name "%2e%2e"
      {"/%252e%252e%252fsecret.txt", 404},
      {"/..\\secret.txt", 403},
      {"/%5c..%5csecret.txt", 403},
      {"/index.html%00.js", 400},
      {"/%00", 400},
      {"/js%0a/main.js", 400},
      {"/./index.html", 403},
      {"/js/./main.js", 403},
      {"/.", 403},
      {"/..", 403},
      {"/js//main.js", 400},
      {"/%", 400},
      {"/%2", 400},
      {"/%zz", 400},
      {"/%2g", 400},
      {"", 400},
      {"index.html", 400},
      {"*", 400},
      {"http://127.0.0.1/index.html", 400},
      {"/../webx/index.html", 403},
      {long_segment, 400},
      {long_target, 414},
      {long_target + "?x", 414},
      {deep_target, 404},
  };
  for (const auto& [target, expected] : hostile) {
    const ResolvedPath resolved = resolve_web_path(root_, target);
    EXPECT_EQ(resolved.status, expected) << target.substr(0, 80);
    EXPECT_TRUE(resolved.file.empty()) << target.substr(0, 80);
    EXPECT_FALSE(resolved.reason.empty()) << target.substr(0, 80);
  }
}

TEST_F(WebRoot, SymlinksLeadingOutAreRefused) {
  std::filesystem::create_symlink(base_ / "secret.txt", root_ / "secret.txt");
  std::filesystem::create_symlink("/", root_ / "everything");
  std::filesystem::create_symlink(base_ / "webx", root_ / "sibling");
  std::filesystem::create_symlink(root_ / "js" / "main.js", root_ / "alias.js");
  EXPECT_EQ(status("/secret.txt"), 403);
  EXPECT_EQ(status("/everything/etc/passwd"), 403);
  EXPECT_EQ(status("/sibling/index.html"), 403);  // a sibling whose name starts like the root's
  EXPECT_EQ(resolve_web_path(root_, "/alias.js").file, std::filesystem::canonical(root_ / "js" / "main.js"));
  // A root given through a symlink is compared canonically.
  std::filesystem::create_symlink(root_, base_ / "link-to-web");
  EXPECT_EQ(resolve_web_path(base_ / "link-to-web", "/js/main.js").status, 200);
  EXPECT_EQ(resolve_web_path(base_ / "link-to-web", "/../secret.txt").status, 403);
}

}  // namespace
}  // namespace stealthcov::serve
