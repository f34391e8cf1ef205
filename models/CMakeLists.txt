# dem_models: contact laws, fluid drag and the DEM right-hand side (implements dem::OdeSystem). No SUNDIALS.
add_library(dem_models
  dem_system.cpp
)
target_include_directories(dem_models PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_models PUBLIC dem_core PRIVATE dem_warnings)
