# dem_core: infrastructure (layout, contact store, neighbour list, config, HDF5 state files). No SUNDIALS.
add_library(dem_core
  contact_store.cpp
  simd_width.cpp       # which SIMD lanes the hot loops use (run-time choice)
  neighbor_list.cpp
  config.cpp
  config_schema.cpp
  state_file_check.cpp
  state_file_read.cpp
  state_file_write.cpp
  snapshot_file.cpp    # a run's states at simulated-time intervals (run.snapshot_interval)
  lattice.cpp
  scene.cpp
  ${DEM_CODE_VERSION_CPP}
)
add_dependencies(dem_core dem_code_version_file)
target_include_directories(dem_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_core PUBLIC Eigen3::Eigen PRIVATE ${HDF5_C_LIBRARIES} tomlplusplus::tomlplusplus dem_warnings)
target_include_directories(dem_core PRIVATE ${HDF5_C_INCLUDE_DIRS})
