#pragma once
// Which Host and Origin headers the server answers, the bar set by Jupyter's and VS Code's
// servers: a Host that is not this server's address, localhost or a name allowed by --allow-host
// is refused (DNS rebinding), and a WebSocket whose Origin is another site's page is refused
// unless --allow-origin names it. No Origin header is a client that is not a browser: allowed.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace stealthcov::serve {

struct AccessPolicy {
  std::string listen_ip;  // the listen address ("127.0.0.1", "::1", "0.0.0.0")
  unsigned short port = 0;
  std::vector<std::string> allowed_hosts;    // from allowed_host_name()
  std::vector<std::string> allowed_origins;  // from allowed_origin(); "*" allows every origin
};

// A --allow-host value as compared (a DNS name or IP address, lower case); null when it is not one.
std::optional<std::string> allowed_host_name(std::string_view name);
// A --allow-origin value as compared: "*", "null" or scheme://host[:port], lower case, no trailing
// '/'; null when it is none of these (a path, say).
std::optional<std::string> allowed_origin(std::string_view origin);

// `host`: the Host header. It must name the listen address (any IP address when listening on all
// of them), localhost or an allowed host; with a port, the listen port.
bool host_allowed(const AccessPolicy& policy, std::string_view host);
// `origin`: the Origin header, empty when there is none; `host`: the (allowed) Host header. The
// server's own page has the origin http://<host>.
bool origin_allowed(const AccessPolicy& policy, std::string_view origin, std::string_view host);

}  // namespace stealthcov::serve
