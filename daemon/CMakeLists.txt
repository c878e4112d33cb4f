# guised: options, config, signals (main.cpp); the threads (engine.cpp). Everything else is lib/.
add_executable(guised main.cpp engine.cpp control.cpp)
target_link_libraries(guised PRIVATE guise_pipeline guise_config guise_io guise_ipc nlohmann_json::nlohmann_json
                      CLI11::CLI11 PkgConfig::SYSTEMD)
target_compile_definitions(guised PRIVATE GUISE_VERSION="${PROJECT_VERSION}")
install(TARGETS guised DESTINATION ${CMAKE_INSTALL_BINDIR})
