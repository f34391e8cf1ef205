# the demark command-line program: it parses and dispatches; the work is in dem_protocols (src/protocols)
add_executable(demark main.cpp inspect.cpp)
target_link_libraries(demark PRIVATE dem_protocols CLI11::CLI11 dem_warnings)
