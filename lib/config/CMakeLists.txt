guise_stage(config PUBLIC guise_core PRIVATE PkgConfig::TOMLPP)
# The packaged guise.toml goes to ${sysconfdir}/guise (top-level install()); search it too.
target_compile_definitions(guise_config PRIVATE GUISE_SYSCONFDIR="${CMAKE_INSTALL_FULL_SYSCONFDIR}")
