# One Boost.Test executable per tests/<folder>/test_*.cpp, labelled by its folder (src, models, integrators, app, …)
# and by kind: "property" (closed forms, conservation laws, convergence orders, invariances), "regression"
# (against stored reference trajectories; the tests/regression folder) or "unit" (everything else).
# Select with ctest -L, e.g. ctest -L property.
find_package(Boost 1.74 REQUIRED COMPONENTS unit_test_framework)

set(DEM_PROPERTY_TESTS test_binary_collision test_plate_and_column test_rolling_and_drag test_packing_fraction
    test_periodic_boundary test_invariance test_jacobian test_rest test_verlet_order test_arkode_closed_forms
    test_arkode_dem test_check_interval test_mristep test_freezing)

# Executables split into several ctest entries by Boost.Test case-name patterns: test_reduced_klu takes ~24 s in
# Release and ~6 min under the sanitizers in one process.
set(DEM_TEST_PARTS_test_reduced_klu "matrix_reuse*" "*trajectory*")

function(dem_test source label)
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE dem_protocols Boost::unit_test_framework dem_warnings)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK
    DEM_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/data" DEM_BINARY="$<TARGET_FILE:demark>")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
  target_link_libraries(${name} PRIVATE ${HDF5_C_LIBRARIES})
  add_dependencies(${name} demark)  # tests/app runs the binary
  if(DEFINED DEM_TEST_PARTS_${name})
    # one ctest entry per case-name pattern, named after it, and "_rest" for every case no pattern takes (so a new
    # case cannot be left out); ctest -j spreads them over the cores
    set(tests "")
    set(rest "")
    foreach(pattern ${DEM_TEST_PARTS_${name}})
      string(REPLACE "*" "" part "${pattern}")
      add_test(NAME ${name}_${part} COMMAND ${name} --log_level=test_suite --run_test=${pattern})
      list(APPEND tests ${name}_${part})
      list(APPEND rest --run_test=!${pattern})
    endforeach()
    add_test(NAME ${name}_rest COMMAND ${name} --log_level=test_suite ${rest})
    list(APPEND tests ${name}_rest)
  else()
    add_test(NAME ${name} COMMAND ${name} --log_level=test_suite)
    set(tests ${name})
  endif()
  set(${name}_tests ${tests} PARENT_SCOPE)  # the ctest entries of this executable
  if(label STREQUAL "regression")
    set(kind regression)
  elseif(name IN_LIST DEM_PROPERTY_TESTS)
    set(kind property)
  else()
    set(kind unit)
  endif()
  set_tests_properties(${tests} PROPERTIES LABELS "${label};${kind}" TIMEOUT 900)
endfunction()

foreach(folder src models integrators protocols app regression robustness)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  foreach(source ${sources})
    dem_test(${source} ${folder})
  endforeach()
endforeach()

# The pile-convergence study takes ~40 s in Release and ~2 min under the sanitizers, the reduced-KLU comparison
# ~30 s (mostly the full KLU and the tight reference on the 3D compressed pile); `ctest -LE slow` skips them
# (.ci/sanitize with DEM_SANITIZE_FAST=1).
set_property(TEST test_arkode_dem ${test_reduced_klu_tests} APPEND PROPERTY LABELS slow)
# ctest -j starts the costliest tests first (without timings of an earlier run, as on a fresh clone, it would start
# them in number order and the longest ones, ~2 min each under the sanitizers, would run last and alone)
set_tests_properties(${test_reduced_klu_tests} PROPERTIES COST 1000)
set_tests_properties(test_arkode_dem PROPERTIES COST 500)
set_tests_properties(test_check_interval PROPERTIES COST 200)

# The tables of benchmarks/RESULTS.md are written by benchmarks/results_tables.py from the committed results;
# this fails (printing the diff) when one differs from what the script prints now.
add_test(NAME results_tables
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/benchmarks/results_tables.py --check
                 ${CMAKE_SOURCE_DIR}/benchmarks/RESULTS.md)
set_tests_properties(results_tables PROPERTIES LABELS "docs;unit" TIMEOUT 60)

# `demark export`: the extended XYZ and VTK files read back with ASE and meshio match the state file column by
# column (tests/app/export_check.py; python3-ase, python3-meshio, python3-h5py).
add_test(NAME export_readback COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/app/export_check.py $<TARGET_FILE:demark>)
set_tests_properties(export_readback PROPERTIES LABELS "app;unit" TIMEOUT 300)
