// Which web pages may use the server (the Origin check of WebSocket handshakes and of REST
// requests that change something) and which Host names it answers to (DNS rebinding). Both
// use one allow-list, built from the configuration: never from the request itself.
#pragma once
#include "plateau/server/config.hpp"

#include <set>
#include <string>
#include <vector>

namespace plateau::server {

class OriginPolicy {
 public:
  /// The allow-list of a server bound to config.host with its HTTP port `http_port`:
  ///  - pages on localhost, 127.0.0.1, [::1] and *.localhost (any port: local development);
  ///  - this server's own pages: http://HOST:http_port for the bind address (every local
  ///    interface address and the host name when bound to 0.0.0.0 or ::);
  ///  - the origin of config.public_url (a proxy in front);
  ///  - every config.allow_origins entry ("*": any origin and any Host).
  OriginPolicy(const ServerConfig& config, int http_port);

  /// True when a request with this Origin header may open a session or change something: no
  /// Origin (not a browser), or an allowed origin. "null" is refused unless "*" is listed.
  bool origin_allowed(const std::string& origin) const;
  /// True when the server answers to this Host header (port ignored). Checked only while
  /// bound to a loopback address, where a foreign name can only come from DNS rebinding: then
  /// the name must be a loopback name, the bind address, or the host of an allowed origin.
  /// An absent Host (HTTP/1.0) is allowed.
  bool host_allowed(const std::string& host_header) const;
  /// True when host_allowed checks anything (bound to loopback, no "*").
  bool checks_host() const { return check_host_; }
  /// The listed origins, for the start-up log.
  std::string describe() const;

 private:
  bool any_ = false;
  bool check_host_ = false;
  std::set<std::string> origins_;  // normalized "scheme://host:port"
  std::set<std::string> hosts_;    // lower-case host names, IPv6 in brackets
};

/// "scheme://host:port" in lower case with the scheme's default port made explicit, or "" when
/// `origin` is not an http(s) origin (a path, query or user part, or a bad port, make it "").
std::string normalize_origin(const std::string& origin);

}  // namespace plateau::server
