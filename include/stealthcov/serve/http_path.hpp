#pragma once
// Which file under the web root an HTTP request target names. Pure and never throwing: it only
// looks at names inside the root (symlinks in the root are followed, and refused when they lead
// out), so a hostile target can neither read a file elsewhere nor end the server.
#include <cstddef>
#include <filesystem>
#include <string_view>

namespace stealthcov::serve {

inline constexpr std::size_t kMaxTargetBytes = 2048;  // a longer request target is 414
inline constexpr std::size_t kMaxSegmentBytes = 255;  // NAME_MAX: a longer path segment is 400

struct ResolvedPath {
  // 200: `file` is a regular file strictly inside the canonical web root, itself canonical.
  // 400: malformed (not origin-form, a bad or NUL or control-character escape, an empty or
  //      over-long segment); 403: a way out of the root (`.` or `..` segments, a backslash, an
  //      encoded slash, a symlink leading out); 404: nothing there; 414: the target is too long.
  int status = 404;
  std::filesystem::path file;
  std::string_view reason;  // why, when not 200 (a static string)
};

// `target` is the request target as received ("/js/main.js?x=1"): the query is dropped, the path
// percent-decoded once and split at '/'; "/" and a trailing '/' name the folder's index.html.
ResolvedPath resolve_web_path(const std::filesystem::path& web_root, std::string_view target) noexcept;

}  // namespace stealthcov::serve
