cmake_minimum_required(VERSION 3.25)
project(demark VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
# sqrt() without the errno path (a compare and a branch around every square root), and floating-point code free
# to be if-converted or scheduled as if it could not trap (nothing reads the exception flags); results unchanged
add_compile_options(-fno-math-errno -fno-trapping-math)

option(DEM_BUILD_TESTS "Build the Boost.Test suite" ON)
option(DEM_BUILD_BENCHMARKS "Build the benchmarks" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)

# the code version written into every state file: `git describe --always --dirty` at every build (not only
# at configure time), into a generated source that is rewritten, and so recompiled, only when it changes
set(DEM_CODE_VERSION_CPP ${CMAKE_BINARY_DIR}/generated/code_version.cpp)
add_custom_target(dem_code_version_file
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUTPUT=${DEM_CODE_VERSION_CPP}
          -P ${CMAKE_SOURCE_DIR}/src/code_version.cmake
  BYPRODUCTS ${DEM_CODE_VERSION_CPP}
  COMMENT "code version")

add_library(dem_warnings INTERFACE)
target_compile_options(dem_warnings INTERFACE -Wall -Wextra -Wpedantic)

add_subdirectory(src)
add_subdirectory(models)
add_subdirectory(integrators)
add_subdirectory(src/protocols)
add_subdirectory(src/app)
if(DEM_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(DEM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
