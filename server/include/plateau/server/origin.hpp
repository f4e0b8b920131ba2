// Which web pages may open a live session: the WebSocket handshake's Origin check.
#pragma once
#include <string>
#include <vector>

namespace plateau::server {

/// True when a WebSocket handshake with this Origin header may open a session:
///  - no Origin (not a browser: scripts, tests, the CLI);
///  - an origin listed in `allowed` (exact "scheme://host[:port]"), or "*" listed;
///  - a page on localhost, 127.0.0.1 or [::1] (any port: local development servers);
///  - a page served by this server: the handshake's host (`host_header`, port stripped) or the
///    bind address `bind_host`, on `http_port`.
/// "null" (file:// pages, sandboxed frames) is refused unless listed.
bool origin_allowed(const std::string& origin, const std::string& host_header,
                    const std::string& bind_host, int http_port,
                    const std::vector<std::string>& allowed);

}  // namespace plateau::server
