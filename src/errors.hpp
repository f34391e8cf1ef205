// errors.hpp — error types. Setup errors throw; the right-hand side returns status codes (ode_system.hpp).
#pragma once

#include <cerrno>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>

namespace dem {

/// A bad configuration key or value. The message names the key and the offending value.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A missing, unreadable or corrupt file. The message names the file.
struct FileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A failed integrator call or a health check between steps. The message names the call, the time and step.
struct IntegrationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Build a message from streamable pieces: error_message("key '", k, "' = ", v).
template <typename... Args>
std::string error_message(const Args&... args) {
  std::ostringstream os;
  os.precision(17);
  (os << ... << args);
  return os.str();
}

/// Why a write failed (errno), in the words a user acts on: a full device or a file-size limit says "no space".
inline std::string write_error_text(int err) {
  if (err == ENOSPC || err == EDQUOT) return "no space left on the device";
  if (err == EFBIG) return "no space: the file exceeds the file-size limit";
  return std::strerror(err);
}

}  // namespace dem
