# dem_integrators: velocity Verlet and the SUNDIALS ARKODE adapters. Sees models only through OdeSystem.
add_library(dem_integrators
  velocity_verlet.cpp
  verlet_kicks_avx2.cpp     # its loops over the state in AVX2 lanes
  arkode_integrator.cpp     # ARKODE adapter: set-up and the step loop (class in arkode_integrator_impl.hpp)
  arkode_tables.cpp         # tables by name, method choice, the FSAL workaround
  arkode_linear_solver.cpp  # KLU / SPGMR and the preconditioner
  arkode_roots.cpp          # root-located contact events
  arkode_counters.cpp       # statistics over Resize/Reset
  reduced_klu.cpp           # Schur-complement KLU on the grain unknowns (linear_solver = "klu_reduced")
  schur_gmres.cpp           # ILU(0)-preconditioned GMRES on the same S (linear_solver = "gmres_reduced")
  serial_vector_ops.cpp     # SUNDIALS' serial vector operations compiled here (Debian's are built at -O0)
  serial_vector_ops_avx2.cpp  # N_VLinearCombination's loop in AVX2 lanes
  sparse_matrix_ops.cpp     # the sparse-matrix operations ARKODE applies to the Newton matrix, likewise
  stability_bound.cpp       # integrator.stability_bound: the step bound from a power-iteration spectral radius
  integrator_factory.cpp
)
# the lanes perform the scalar loops' operations exactly: no a·b + c fused into one rounding
set_source_files_properties(verlet_kicks_avx2.cpp serial_vector_ops_avx2.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# the compiled SUNDIALS operations are exactly the library's (no FMA); the vector ones at -O2 with loop
# vectorisation rather than -O3, whose code for the index-order sums ran at half the speed (N_VWrmsNorm 1.08 vs
# 0.54 ns per component, 6,872 components; N_VLinearCombination of 5 terms 1.07 vs 0.90 ns)
set_source_files_properties(sparse_matrix_ops.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
set_source_files_properties(serial_vector_ops.cpp PROPERTIES COMPILE_OPTIONS
  "-ffp-contract=off;$<$<CONFIG:Release>:-O2;-ftree-loop-vectorize>")
target_include_directories(dem_integrators PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# SUNDIALS::sunlinsolklu_shared brings SUNDIALS::KLU (libklu, amd, colamd, btf, suitesparseconfig)
target_link_libraries(dem_integrators
  PUBLIC dem_core
  PRIVATE SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunlinsolklu_shared
          SUNDIALS::sunmatrixsparse_shared SUNDIALS::sunlinsolspgmr_shared dem_warnings)
