# One Boost.Test executable per tests/<folder>/test_*.cpp, labelled by folder (src, models, integrators, app, robustness).
find_package(Boost 1.74 REQUIRED COMPONENTS unit_test_framework)

function(dem_test source label)
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE dem_core dem_models dem_integrators Boost::unit_test_framework dem_warnings)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK
    DEM_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/data" DEM_BINARY="$<TARGET_FILE:demark>")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
  target_link_libraries(${name} PRIVATE ${HDF5_C_LIBRARIES})
  add_dependencies(${name} demark)  # tests/app runs the binary
  add_test(NAME ${name} COMMAND ${name} --log_level=test_suite)
  set_tests_properties(${name} PROPERTIES LABELS ${label} TIMEOUT 900)
endfunction()

foreach(folder src models integrators app robustness)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  foreach(source ${sources})
    dem_test(${source} ${folder})
  endforeach()
endforeach()

# The pile-convergence study takes ~40 s in Release and ~2 min under the sanitizers; `ctest -LE slow` skips it
# (.ci/sanitize with DEM_SANITIZE_FAST=1).
set_tests_properties(test_arkode_dem PROPERTIES LABELS "integrators;slow")
