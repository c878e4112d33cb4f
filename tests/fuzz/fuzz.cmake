# Fuzzers of every parser of untrusted input (libFuzzer, clang, ASan+UBSan), one ctest each
# labelled `fuzz`: a fixed short run (GUISE_FUZZ_TIME, default 15 s) from the committed seeds
# in tests/fuzz/corpus/NAME/. Each is built by tests/fuzz/run_fuzz.sh from only the guise
# sources it needs, outside the main (gcc) build: `ctest -L fuzz` builds and runs them all.
#
# guise_fuzz(NAME SOURCES lib/... [PKG pkg-config modules] [LIBS -l...] [CFLAGS -D...])
function(guise_fuzz name)
  cmake_parse_arguments(F "" "" "SOURCES;PKG;LIBS;CFLAGS" ${ARGN})
  add_test(NAME fuzz.${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh ${name} "${F_SOURCES}"
                   "${F_PKG}" "${F_LIBS}" "${F_CFLAGS}")
  set_tests_properties(fuzz.${name} PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}"
                       TIMEOUT 300 LABELS fuzz)
endfunction()

# The control protocol's request parser (lib/ipc/protocol.cpp): bytes from any local client.
guise_fuzz(protocol SOURCES lib/ipc/protocol.cpp lib/core/error.cpp PKG fmt)
# Source and sink specs (lib/io/spec.cpp): --source, --sink and the config's strings.
guise_fuzz(spec SOURCES lib/io/spec.cpp lib/core/error.cpp PKG fmt)
# The TOML config (lib/config): guise.toml and its drop-ins, parsed from text.
guise_fuzz(config SOURCES lib/config/config.cpp lib/config/value.cpp lib/config/suggest.cpp
                          lib/core/pixel_format.cpp
                          lib/core/error.cpp
           PKG fmt tomlplusplus spdlog CFLAGS -I/usr/include/opencv4 LIBS -lopencv_core -lopencv_imgproc)
# .pts landmark files (lib/track/pts.cpp), parsed from text.
guise_fuzz(pts SOURCES lib/track/pts.cpp lib/core/error.cpp PKG fmt eigen3)
# MJPEG frames from a camera (lib/core/mjpeg_decoder.cpp, libjpeg-turbo).
guise_fuzz(mjpeg SOURCES lib/core/mjpeg_decoder.cpp lib/core/error.cpp PKG fmt libturbojpeg
           CFLAGS -I/usr/include/opencv4 LIBS -lopencv_core)
# avatar.json (lib/avatar/package.cpp parse_package), against a small image of its own.
guise_fuzz(avatar SOURCES lib/avatar/package.cpp lib/avatar/image_file.cpp lib/avatar/matte.cpp lib/core/error.cpp
           PKG fmt eigen3
           CFLAGS -I/usr/include/opencv4 LIBS -lopencv_core -lopencv_imgproc -lopencv_imgcodecs)
# The user profile (lib/pipeline/profile.cpp parse_profile): profile.json, parsed from text.
guise_fuzz(profile SOURCES lib/pipeline/profile.cpp lib/core/error.cpp PKG fmt eigen3 nlohmann_json)
