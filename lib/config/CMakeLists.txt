guise_stage(config PUBLIC guise_core PRIVATE PkgConfig::TOMLPP)
# The packaged guise.toml goes to ${sysconfdir}/xdg/guise (packaging/package.cmake), or
# /etc/xdg/guise when installed under /usr; search it too.
target_compile_definitions(guise_config PRIVATE GUISE_SYSCONFDIR="${CMAKE_INSTALL_FULL_SYSCONFDIR}")
