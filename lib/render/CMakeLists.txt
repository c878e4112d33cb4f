# EGL + GLES 3 for the GLES renderer (Debian: libegl-dev libgles-dev; at run time libegl1
# libgles2 libegl-mesa0 libgl1-mesa-dri for Mesa's surfaceless llvmpipe).
pkg_check_modules(GUISE_GLES REQUIRED IMPORTED_TARGET egl glesv2)
guise_stage(render PUBLIC guise_core guise_avatar PRIVATE PkgConfig::GUISE_GLES)
