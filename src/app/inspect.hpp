#pragma once
#include <string>
namespace dem {
/// Print a summary of a state file; FileError if it is missing or corrupt.
int inspect_state(const std::string& path);
}  // namespace dem
