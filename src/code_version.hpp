// code_version.hpp — the `git describe --always --dirty` of the build, written into every state file.
// Defined in the generated build/generated/code_version.cpp (src/code_version.cmake, run at every build).
#pragma once

namespace dem {
const char* code_version();
}
