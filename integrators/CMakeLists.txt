# dem_integrators: velocity Verlet and the SUNDIALS ARKODE adapters. Sees models only through OdeSystem.
add_library(dem_integrators
  velocity_verlet.cpp
  arkode_integrator.cpp
  integrator_factory.cpp
)
target_include_directories(dem_integrators PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# SUNDIALS::sunlinsolklu_shared brings SUNDIALS::KLU (libklu, amd, colamd, btf, suitesparseconfig)
target_link_libraries(dem_integrators
  PUBLIC dem_core
  PRIVATE SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunlinsolklu_shared
          SUNDIALS::sunmatrixsparse_shared SUNDIALS::sunlinsolspgmr_shared dem_warnings)
