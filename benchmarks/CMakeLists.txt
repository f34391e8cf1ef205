# benchmarks: not run by ctest; each prints its figures (see benchmarks/RESULTS.md).
add_executable(bench_verlet bench_verlet.cpp)
target_link_libraries(bench_verlet PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings)

# one neighbour search, as every rebuild runs it (issue 10 §3)
add_executable(bench_neighbors bench_neighbors.cpp)
target_link_libraries(bench_neighbors PRIVATE dem_core CLI11::CLI11 dem_warnings)

# work-precision points (issue 8); the scenes are shared with tests/regression
add_executable(bench_accuracy bench_accuracy.cpp)
target_compile_definitions(bench_accuracy PRIVATE DEM_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_include_directories(bench_accuracy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(bench_accuracy PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings
  ${HDF5_C_LIBRARIES})

# KLU fill of I − γJ per ordering on a saved bed (issue 10 §2)
add_executable(klu_fill klu_fill.cpp)
target_link_libraries(klu_fill PRIVATE dem_core dem_models dem_integrators SUNDIALS::sunlinsolklu_shared dem_warnings)

# periodic tiling of a settled bed (issue 10 §2, §4)
add_executable(tile_bed tile_bed.cpp)
target_link_libraries(tile_bed PRIVATE dem_core dem_warnings)

# Debian's serial N_Vector operations against the compiled ones, ns per component (issue 10 §2)
add_executable(bench_vector_ops bench_vector_ops.cpp)
target_link_libraries(bench_vector_ops PRIVATE dem_integrators CLI11::CLI11 dem_warnings)

# one force evaluation: Verlet's force pass against the continuous rhs of an ERK stage
add_executable(bench_evaluation bench_evaluation.cpp)
target_link_libraries(bench_evaluation PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings)
# the same bed in another grain order (grain_order.sh)
add_executable(reorder_bed reorder_bed.cpp)
target_link_libraries(reorder_bed PRIVATE dem_core dem_warnings)
add_executable(bed_jacobian bed_jacobian.cpp)
target_link_libraries(bed_jacobian PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings)
