# benchmarks: not run by ctest; each prints its figures (see README "Results").
add_executable(bench_verlet bench_verlet.cpp ${CMAKE_SOURCE_DIR}/src/app/run_scene.cpp ${CMAKE_SOURCE_DIR}/src/app/preflight.cpp)
target_include_directories(bench_verlet PRIVATE ${CMAKE_SOURCE_DIR}/src/app)
target_link_libraries(bench_verlet PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings)
