# dem_models: contact laws, fluid drag and the DEM right-hand side (implements dem::OdeSystem). No SUNDIALS.
add_library(dem_models
  dem_system.cpp       # construction, slot table, rebuild, E14, bed_at, factory
  dem_rhs.cpp          # rhs, body forces, Verlet history pass, S(tol) force pass
  dem_jacobian.cpp     # Jacobian pattern, values, J·v (forward-mode AD of the slot kernel)
  dem_diagnostics.cpp  # diagnostics, rest report, P4 probe
  contact_simd.cpp     # the Verlet pair kernel in SIMD lanes: pair table, choice of kernel
  contact_simd_avx2.cpp  # ... in AVX2 (4 lanes)
  contact_simd_avx512.cpp  # ... in AVX-512 (8 lanes)
  body_simd_avx2.cpp   # body forces (the usual case) in AVX2 lanes
  phi_simd.cpp         # the 3D packing-fraction pair terms in SIMD lanes: table, choice of kernel (kernels in contact_simd_*)
)
target_include_directories(dem_models PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_models PUBLIC dem_core PRIVATE dem_warnings)
# The lanes kernels perform the scalar kernel's operations exactly (contact_simd.hpp): no a·b + c fused into one
# rounding, which GCC does by default once the target has FMA (AVX-512 implies it)
set_source_files_properties(contact_simd_avx2.cpp contact_simd_avx512.cpp body_simd_avx2.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
