# One Boost.Test executable per tests/<folder>/test_*.cpp, labelled by its folder (src, models, integrators, app, …)
# and by kind: "property" (closed forms, conservation laws, convergence orders, invariances), "regression"
# (against stored reference trajectories; the tests/regression folder) or "unit" (everything else).
# Select with ctest -L, e.g. ctest -L property.
find_package(Boost 1.74 REQUIRED COMPONENTS unit_test_framework)

set(DEM_PROPERTY_TESTS test_binary_collision test_plate_and_column test_rolling_and_drag test_packing_fraction
    test_periodic_boundary test_invariance test_jacobian test_rest test_verlet_order test_arkode_closed_forms
    test_arkode_dem test_check_interval)

function(dem_test source label)
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE dem_core dem_models dem_integrators Boost::unit_test_framework dem_warnings)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK
    DEM_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/data" DEM_BINARY="$<TARGET_FILE:demark>")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
  target_link_libraries(${name} PRIVATE ${HDF5_C_LIBRARIES})
  add_dependencies(${name} demark)  # tests/app runs the binary
  if(name STREQUAL "test_reduced_klu")
    # ~24 s in Release, ~6 min under the sanitizers in one process: three ctest entries over disjoint sets of its
    # cases, so ctest -j spreads them over the cores. The last entry runs every case the first two do not, so a
    # new case cannot be left out.
    set(parts "matrix_reuse" "trajectory" "rest")
    set(filters_matrix_reuse "--run_test=matrix_reuse*")
    set(filters_trajectory "--run_test=*trajectory*")
    set(filters_rest "--run_test=!matrix_reuse*" "--run_test=!*trajectory*")
    set(tests "")
    foreach(part ${parts})
      add_test(NAME ${name}_${part} COMMAND ${name} --log_level=test_suite ${filters_${part}})
      list(APPEND tests ${name}_${part})
    endforeach()
  else()
    add_test(NAME ${name} COMMAND ${name} --log_level=test_suite)
    set(tests ${name})
  endif()
  if(label STREQUAL "regression")
    set(kind regression)
  elseif(name IN_LIST DEM_PROPERTY_TESTS)
    set(kind property)
  else()
    set(kind unit)
  endif()
  set_tests_properties(${tests} PROPERTIES LABELS "${label};${kind}" TIMEOUT 900)
endfunction()

foreach(folder src models integrators app regression robustness)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  foreach(source ${sources})
    dem_test(${source} ${folder})
  endforeach()
endforeach()

# The pile-convergence study takes ~40 s in Release and ~2 min under the sanitizers, the reduced-KLU comparison
# ~30 s (mostly the full KLU and the tight reference on the 3D compressed pile); `ctest -LE slow` skips them
# (.ci/sanitize with DEM_SANITIZE_FAST=1).
set(reduced_klu_parts test_reduced_klu_matrix_reuse test_reduced_klu_trajectory test_reduced_klu_rest)
set_property(TEST test_arkode_dem ${reduced_klu_parts} APPEND PROPERTY LABELS slow)
# ctest -j starts the costliest tests first (without timings of an earlier run, as on a fresh clone, it would start
# them in number order and the longest ones, ~2 min each under the sanitizers, would run last and alone)
set_tests_properties(${reduced_klu_parts} PROPERTIES COST 1000)
set_tests_properties(test_arkode_dem PROPERTIES COST 500)
set_tests_properties(test_check_interval PROPERTIES COST 200)
