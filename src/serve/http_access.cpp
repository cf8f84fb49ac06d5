#include "stealthcov/serve/http_access.hpp"

#include <algorithm>
#include <cctype>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it

#include <boost/asio/ip/address.hpp>

namespace stealthcov::serve {
namespace {

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

bool is_port(std::string_view text) {
  return !text.empty() && text.size() <= 5 &&
         std::all_of(text.begin(), text.end(), [](unsigned char c) { return std::isdigit(c); });
}

bool is_dns_name(std::string_view name) {
  return !name.empty() && name.size() <= 253 && std::all_of(name.begin(), name.end(), [](unsigned char c) {
           return std::isalnum(c) || c == '-' || c == '.';
         });
}

std::optional<boost::asio::ip::address> ip_address(std::string_view text) {
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(std::string(text), ec);
  return ec ? std::nullopt : std::optional(address);
}

// "name[:port]" or "[v6][:port]": the name (without brackets) and the port, when well formed.
std::optional<std::pair<std::string, std::string_view>> split_host(std::string_view host) {
  std::string_view name = host, port;
  if (host.starts_with('[')) {
    const std::size_t close = host.find(']');
    if (close == std::string_view::npos) return std::nullopt;
    name = host.substr(1, close - 1);
    const std::string_view rest = host.substr(close + 1);
    if (!rest.empty() && !rest.starts_with(':')) return std::nullopt;
    if (!rest.empty()) port = rest.substr(1);
    if (!ip_address(name) || !ip_address(name)->is_v6()) return std::nullopt;
  } else if (const std::size_t colon = host.find(':'); colon != std::string_view::npos) {
    name = host.substr(0, colon);
    port = host.substr(colon + 1);
    if (port.empty()) return std::nullopt;
  }
  if (!port.empty() && !is_port(port)) return std::nullopt;
  if (name.empty()) return std::nullopt;
  return std::pair{lower(name), port};
}

}  // namespace

std::optional<std::string> allowed_host_name(std::string_view name) {
  if (name.starts_with('[') && name.ends_with(']')) name = name.substr(1, name.size() - 2);
  if (const auto address = ip_address(name)) return address->to_string();
  if (!is_dns_name(name)) return std::nullopt;
  return lower(name);
}

std::optional<std::string> allowed_origin(std::string_view origin) {
  if (origin == "*" || origin == "null") return std::string(origin);
  std::string text = lower(origin);
  const std::size_t scheme_end = text.find("://");
  if (scheme_end == std::string::npos || scheme_end == 0) return std::nullopt;
  if (text.size() > scheme_end + 3 && text.ends_with('/')) text.pop_back();
  const std::string_view scheme = std::string_view(text).substr(0, scheme_end);
  if (!std::all_of(scheme.begin(), scheme.end(),
                   [](unsigned char c) { return std::isalnum(c) || c == '+' || c == '-' || c == '.'; })) {
    return std::nullopt;
  }
  const std::string_view authority = std::string_view(text).substr(scheme_end + 3);
  if (authority.find_first_of("/?#@") != std::string_view::npos) return std::nullopt;
  // file:// has no host; every other origin has one.
  if (!authority.empty() && !split_host(authority)) return std::nullopt;
  if (authority.empty() && scheme != "file") return std::nullopt;
  return text;
}

bool host_allowed(const AccessPolicy& policy, std::string_view host) {
  const auto parts = split_host(host);
  if (!parts) return false;
  const auto& [name, port] = *parts;
  if (!port.empty() && port != std::to_string(policy.port)) return false;
  if (name == "localhost") return true;
  if (std::find(policy.allowed_hosts.begin(), policy.allowed_hosts.end(), name) != policy.allowed_hosts.end()) {
    return true;
  }
  const auto address = ip_address(name), listen = ip_address(policy.listen_ip);
  if (!address || !listen) return false;
  return listen->is_unspecified() || *address == *listen;
}

bool origin_allowed(const AccessPolicy& policy, std::string_view origin, std::string_view host) {
  if (origin.empty()) return true;
  const std::string given = lower(origin);
  if (given == "http://" + lower(host)) return true;
  return std::any_of(policy.allowed_origins.begin(), policy.allowed_origins.end(),
                     [&](const std::string& allowed) { return allowed == "*" || allowed == given; });
}

}  // namespace stealthcov::serve
