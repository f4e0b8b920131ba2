#pragma once
// Small socket helpers shared by the HTTP front and the /ws tunnel.

#include <cstddef>

namespace plateau::server {

/// Writes all of `data` to a (possibly non-blocking) socket, waiting for room while the peer
/// reads. False when the connection fails (an error, a hang-up) or no byte can be written for
/// `stall_ms` milliseconds.
bool send_all(int fd, const char* data, std::size_t size, int stall_ms);

}  // namespace plateau::server
