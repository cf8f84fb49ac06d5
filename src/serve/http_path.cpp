#include "stealthcov/serve/http_path.hpp"

#include <algorithm>
#include <string>
#include <system_error>
#include <vector>

namespace stealthcov::serve {
namespace {

constexpr std::string_view kIndex = "index.html";

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

ResolvedPath refused(int status, std::string_view reason) { return {status, {}, reason}; }

// Whether `path` lies strictly inside `root`, both canonical.
bool strictly_inside(const std::filesystem::path& root, const std::filesystem::path& path) {
  auto r = root.begin(), p = path.begin();
  for (; r != root.end(); ++r, ++p) {
    if (p == path.end() || *r != *p) return false;
  }
  return p != path.end();
}

ResolvedPath resolve(const std::filesystem::path& web_root, std::string_view target) {
  if (target.size() > kMaxTargetBytes) return refused(414, "the request target is too long");
  target = target.substr(0, target.find('?'));
  if (target.empty() || target.front() != '/') return refused(400, "the target must be a path starting with '/'");

  // Decode once, segment by segment; an escape never makes a separator.
  std::vector<std::string> segments(1);
  for (std::size_t k = 1; k < target.size(); ++k) {
    char c = target[k];
    if (c == '/') {
      if (segments.back().empty()) return refused(400, "the path has an empty segment");
      segments.emplace_back();
      continue;
    }
    if (c == '%') {
      const int high = k + 2 < target.size() ? hex_value(target[k + 1]) : -1;
      const int low = k + 2 < target.size() ? hex_value(target[k + 2]) : -1;
      if (high < 0 || low < 0) return refused(400, "the path has a malformed percent escape");
      c = static_cast<char>(16 * high + low);
      k += 2;
      if (c == '/') return refused(403, "the path has an encoded '/'");
    }
    if (c == '\\') return refused(403, "the path has a backslash");
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return refused(400, "the path has a control character");
    segments.back().push_back(c);
    if (segments.back().size() > kMaxSegmentBytes) return refused(400, "a path segment is too long");
  }
  if (segments.back().empty()) segments.back() = kIndex;  // "/" or ".../"
  for (const std::string& segment : segments) {
    if (segment == "." || segment == "..") return refused(403, "the path has a '.' or '..' segment");
  }

  std::error_code ec;
  const std::filesystem::path root = std::filesystem::canonical(web_root, ec);
  if (ec) return refused(404, "the web root is missing");
  std::filesystem::path path = root;
  for (const std::string& segment : segments) path /= segment;
  const std::filesystem::path file = std::filesystem::canonical(path, ec);
  if (ec) return refused(404, "not found");
  if (!strictly_inside(root, file)) return refused(403, "the path leads out of the web root");
  if (!std::filesystem::is_regular_file(file, ec) || ec) return refused(404, "not found");
  return {200, file, {}};
}

}  // namespace

ResolvedPath resolve_web_path(const std::filesystem::path& web_root, std::string_view target) noexcept {
  try {
    return resolve(web_root, target);
  } catch (...) {  // std::bad_alloc from a path; every file system call reports through error_code
    return refused(404, "the path could not be resolved");
  }
}

}  // namespace stealthcov::serve
