# the demark command-line program
add_executable(demark main.cpp run_scene.cpp inspect.cpp preflight.cpp)
target_link_libraries(demark PRIVATE dem_core dem_models dem_integrators CLI11::CLI11 dem_warnings)
