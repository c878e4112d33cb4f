# The preview window is a module of its own (lib/preview), loaded with dlopen() when a
# preview is asked for (preview_loader.cpp): guise_io links no GLFW and no desktop GL.
set(io_private opencv_videoio opencv_imgcodecs opencv_imgproc ${CMAKE_DL_LIBS})
if(LIBCAMERA_FOUND)
  list(APPEND io_private PkgConfig::LIBCAMERA)
endif()
# The pipewire sink (a camera node for the portal, browsers, Flatpak apps).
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
target_compile_definitions(guise_io PRIVATE
                           GUISE_PREVIEW_MODULE_DIR="${CMAKE_INSTALL_PREFIX}/${GUISE_PREVIEW_MODULE_SUBDIR}")
