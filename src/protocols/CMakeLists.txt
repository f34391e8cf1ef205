# dem_protocols: the paper's workflow as a library (SPEC §8, P0–P10): the run driver (one phase of integration
# with progress, S(tol) checks, checkpoints and atomic output), the phases built on it, and the measurements of
# a bed (surface, F_gc⁰, F_gc, mobility, flow response, compaction). The CLI (src/app), the sweeps and the tests
# call it. One file per phase or measurement; every .cpp here belongs to the library.
file(GLOB DEM_PROTOCOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(dem_protocols ${DEM_PROTOCOL_SOURCES})
target_include_directories(dem_protocols PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_protocols PUBLIC dem_core dem_models dem_integrators PRIVATE tomlplusplus::tomlplusplus ${HDF5_C_LIBRARIES} dem_warnings)
target_include_directories(dem_protocols PRIVATE ${HDF5_C_INCLUDE_DIRS})  # the sweep tables (sweep.cpp)
