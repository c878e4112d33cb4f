# The preview blits with legacy GL 2.1 calls; GLFW itself only loads the context.
set(io_private opencv_videoio opencv_imgcodecs opencv_imgproc glfw OpenGL::GL)
if(LIBCAMERA_FOUND)
  list(APPEND io_private PkgConfig::LIBCAMERA)
endif()
# The pipewire sink (a camera node for the portal, browsers, Flatpak apps) when
# libpipewire-0.3 is there; without it guised builds and the sink says how to get it.
pkg_check_modules(PIPEWIRE IMPORTED_TARGET libpipewire-0.3)
if(PIPEWIRE_FOUND)
  list(APPEND io_private PkgConfig::PIPEWIRE)
endif()
guise_stage(io PUBLIC guise_core PRIVATE ${io_private})
if(LIBCAMERA_FOUND)
  target_compile_definitions(guise_io PRIVATE GUISE_HAVE_LIBCAMERA=1)
endif()
if(PIPEWIRE_FOUND)
  target_compile_definitions(guise_io PRIVATE GUISE_HAVE_PIPEWIRE=1)
endif()
