// The HTTP request target the server resolves under its web root (the project's web/). Whatever
// the target, the resolver answers one of its documented statuses, never throws (it is noexcept,
// so an exception is a crash), and a 200 names a regular file strictly inside the root.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string_view>

#include "stealthcov/serve/http_path.hpp"

namespace {

bool strictly_inside(const std::filesystem::path& file, const std::filesystem::path& root) {
  auto f = file.begin();
  for (auto r = root.begin(); r != root.end(); ++r, ++f) {
    if (f == file.end() || *f != *r) return false;
  }
  return f != file.end();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path kRoot = std::filesystem::canonical(STEALTHCOV_WEB_ROOT);
  const std::string_view target(reinterpret_cast<const char*>(data), size);
  const stealthcov::serve::ResolvedPath resolved = stealthcov::serve::resolve_web_path(kRoot, target);
  switch (resolved.status) {
    case 200:
      if (!strictly_inside(resolved.file, kRoot) || !std::filesystem::is_regular_file(resolved.file) ||
          std::filesystem::canonical(resolved.file) != resolved.file) {
        __builtin_trap();
      }
      break;
    case 400: case 403: case 404: case 414: break;
    default: __builtin_trap();
  }
  return 0;
}
