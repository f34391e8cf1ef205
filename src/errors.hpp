// errors.hpp — error types. Setup errors throw; the right-hand side returns status codes (ode_system.hpp).
#pragma once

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

}  // namespace dem
