#include "plateau/server/origin.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <unistd.h>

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

bool is_loopback_name(const std::string& host) {
  return host == "localhost" || host == "127.0.0.1" || host == "[::1]" ||
         (host.size() > 10 && host.compare(host.size() - 10, 10, ".localhost") == 0);
}

// A bind address as it appears in a URL: IPv6 in brackets, lower case.
std::string url_host(const std::string& host) {
  if (host.find(':') != std::string::npos && (host.empty() || host[0] != '[')) {
    return "[" + lower(host) + "]";
  }
  return lower(host);
}

bool is_wildcard(const std::string& host) { return host.empty() || host == "0.0.0.0" || host == "::"; }

bool is_loopback_bind(const std::string& host) {
  if (host == "localhost" || host == "::1" || host == "[::1]") return true;
  in_addr a{};
  return ::inet_pton(AF_INET, host.c_str(), &a) == 1 && (ntohl(a.s_addr) >> 24) == 127;
}

// Every address of this machine's interfaces, as URL hosts.
std::vector<std::string> interface_hosts() {
  std::vector<std::string> out;
  ifaddrs* list = nullptr;
  if (::getifaddrs(&list) != 0) return out;
  for (const ifaddrs* i = list; i; i = i->ifa_next) {
    if (!i->ifa_addr) continue;
    char text[INET6_ADDRSTRLEN] = {};
    if (i->ifa_addr->sa_family == AF_INET) {
      const auto* a = reinterpret_cast<const sockaddr_in*>(i->ifa_addr);
      if (::inet_ntop(AF_INET, &a->sin_addr, text, sizeof text)) out.emplace_back(text);
    } else if (i->ifa_addr->sa_family == AF_INET6) {
      const auto* a = reinterpret_cast<const sockaddr_in6*>(i->ifa_addr);
      if (IN6_IS_ADDR_LINKLOCAL(&a->sin6_addr)) continue;  // needs a zone id in a URL
      if (::inet_ntop(AF_INET6, &a->sin6_addr, text, sizeof text)) {
        out.push_back("[" + std::string(text) + "]");
      }
    }
  }
  ::freeifaddrs(list);
  return out;
}

}  // namespace

std::string normalize_origin(const std::string& origin) {
  const std::string o = lower(origin);
  const std::size_t scheme_end = o.find("://");
  if (scheme_end == std::string::npos) return "";  // "null" and anything malformed
  const std::string scheme = o.substr(0, scheme_end);
  if (scheme != "http" && scheme != "https") return "";
  const std::string authority = o.substr(scheme_end + 3);
  if (authority.empty() || authority.find_first_of("/?#@ ") != std::string::npos) return "";
  const std::string host = strip_port(authority);
  if (host.empty() || (host[0] == '[' && host.back() != ']')) return "";
  int port = scheme == "https" ? 443 : 80;
  const std::string rest = authority.substr(host.size());
  if (!rest.empty()) {
    if (rest[0] != ':' || rest.size() < 2 || rest.size() > 6) return "";
    port = 0;
    for (std::size_t i = 1; i < rest.size(); ++i) {
      if (!std::isdigit(static_cast<unsigned char>(rest[i]))) return "";
      port = port * 10 + (rest[i] - '0');
    }
    if (port < 1 || port > 65535) return "";
  }
  return scheme + "://" + host + ":" + std::to_string(port);
}

OriginPolicy::OriginPolicy(const ServerConfig& config, int http_port) {
  const std::string port = std::to_string(http_port);
  std::vector<std::string> own;
  if (is_wildcard(config.host)) {
    own = interface_hosts();
    char name[256] = {};
    if (::gethostname(name, sizeof name - 1) == 0 && name[0]) own.push_back(lower(name));
  } else {
    own.push_back(url_host(config.host));
  }
  for (const std::string& h : own) {
    origins_.insert("http://" + h + ":" + port);
    hosts_.insert(h);
  }
  std::vector<std::string> listed = config.allow_origins;
  if (!config.public_url.empty()) {
    // Its origin: scheme and authority, without a path.
    const std::size_t scheme_end = config.public_url.find("://");
    const std::size_t path =
        scheme_end == std::string::npos ? std::string::npos
                                        : config.public_url.find('/', scheme_end + 3);
    listed.push_back(config.public_url.substr(0, path));
  }
  for (const std::string& entry : listed) {
    if (entry == "*") {
      any_ = true;
      continue;
    }
    const std::string o = normalize_origin(entry);
    if (o.empty()) continue;  // cli_serve refuses these before they get here
    origins_.insert(o);
    const std::string authority = o.substr(o.find("://") + 3);
    hosts_.insert(strip_port(authority));
  }
  check_host_ = !any_ && is_loopback_bind(config.host);
}

bool OriginPolicy::origin_allowed(const std::string& origin) const {
  if (origin.empty() || any_) return true;
  const std::string o = normalize_origin(origin);
  if (o.empty()) return false;
  if (origins_.count(o)) return true;
  const std::string authority = o.substr(o.find("://") + 3);
  return is_loopback_name(strip_port(authority));
}

bool OriginPolicy::host_allowed(const std::string& host_header) const {
  if (!check_host_ || host_header.empty()) return true;
  const std::string host = lower(strip_port(host_header));
  return is_loopback_name(host) || hosts_.count(host) > 0;
}

std::string OriginPolicy::describe() const {
  std::string out = any_ ? "any origin" : "localhost (any port)";
  for (const std::string& o : origins_) out += ", " + o;
  return out;
}

}  // namespace plateau::server
