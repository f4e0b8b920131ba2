#include "plateau/server/origin.hpp"

#include <algorithm>
#include <cctype>

namespace plateau::server {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Host without its port: "example.org:8080" -> "example.org", "[::1]:80" -> "[::1]".
std::string strip_port(const std::string& authority) {
  if (!authority.empty() && authority[0] == '[') {
    const std::size_t close = authority.find(']');
    return close == std::string::npos ? authority : authority.substr(0, close + 1);
  }
  return authority.substr(0, authority.find(':'));
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "127.0.0.1" || host == "[::1]" ||
         (host.size() > 10 && host.compare(host.size() - 10, 10, ".localhost") == 0);
}

}  // namespace

bool origin_allowed(const std::string& origin, const std::string& host_header,
                    const std::string& bind_host, int http_port,
                    const std::vector<std::string>& allowed) {
  if (origin.empty()) return true;
  for (const std::string& a : allowed) {
    if (a == "*" || lower(a) == lower(origin)) return true;
  }
  const std::string o = lower(origin);
  const std::size_t scheme_end = o.find("://");
  if (scheme_end == std::string::npos) return false;  // "null" and anything malformed
  const std::string scheme = o.substr(0, scheme_end);
  if (scheme != "http" && scheme != "https") return false;
  const std::string authority = o.substr(scheme_end + 3);
  if (authority.empty() || authority.find('/') != std::string::npos) return false;
  const std::string host = strip_port(authority);
  if (is_loopback(host)) return true;

  int port = scheme == "https" ? 443 : 80;
  const std::string rest = authority.substr(host.size());
  if (!rest.empty()) {
    if (rest[0] != ':' || rest.size() < 2 || rest.size() > 6) return false;
    port = 0;
    for (std::size_t i = 1; i < rest.size(); ++i) {
      if (!std::isdigit(static_cast<unsigned char>(rest[i]))) return false;
      port = port * 10 + (rest[i] - '0');
    }
  }
  if (port != http_port) return false;
  // The page and the socket share a host name when the browser loaded the page from us.
  return host == lower(strip_port(host_header)) || host == lower(bind_host);
}

}  // namespace plateau::server
