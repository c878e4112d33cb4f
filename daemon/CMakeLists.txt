# guised: options, config, signals and sd_notify (main.cpp) over the engine of lib/runtime.
add_executable(guised main.cpp)
target_link_libraries(guised PRIVATE guise_runtime CLI11::CLI11 PkgConfig::SYSTEMD)
target_compile_definitions(guised PRIVATE GUISE_VERSION="${PROJECT_VERSION}")
# The preview window, loaded when asked for (lib/preview).
add_dependencies(guised guise_preview)
install(TARGETS guised DESTINATION ${CMAKE_INSTALL_BINDIR})
