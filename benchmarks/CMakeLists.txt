# benchmarks: not run by ctest; each prints its figures (see README "Results").
add_executable(bench_verlet bench_verlet.cpp)
target_link_libraries(bench_verlet PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings)
