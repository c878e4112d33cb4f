cmake_minimum_required(VERSION 3.25)
project(guise VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Anonymising virtual camera for Linux video calls")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(GUISE_BUILD_TESTS "Build the unit and integration tests" ON)
option(GUISE_BUILD_BENCH "Build the Google Benchmark programs" ON)

add_compile_options(-Wall -Wextra -Wpedantic)
option(GUISE_WERROR "Treat compiler warnings as errors (CI)" OFF)
if(GUISE_WERROR)
  add_compile_options(-Werror)
endif()

# Sanitizer builds (tests/sanitize/run.sh, docs/testing.md): address,undefined or thread.
# Every target of the tree is instrumented; a report aborts the process (no recovery), so
# a test that trips one fails.
set(GUISE_SANITIZE "" CACHE STRING "Sanitizers: address,undefined | thread | empty for none")
if(GUISE_SANITIZE)
  if(NOT GUISE_SANITIZE MATCHES "^(address,undefined|undefined,address|address|undefined|thread)$")
    message(FATAL_ERROR "GUISE_SANITIZE='${GUISE_SANITIZE}': use address,undefined, thread, "
                        "address or undefined (or leave it empty)")
  endif()
  add_compile_options(-fsanitize=${GUISE_SANITIZE} -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${GUISE_SANITIZE})
  add_compile_definitions(GUISE_SANITIZED=1)
endif()

# Every dependency is a Debian 12 package (scripts/debian-packages.txt).
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio objdetect)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(glfw3 3.3 REQUIRED)
find_package(OpenGL REQUIRED)
find_package(dlib REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
pkg_check_modules(LIBCAMERA IMPORTED_TARGET libcamera)
# The pipewire sink (lib/io) and the e2e harness's consumer (tests/) when libpipewire-0.3
# is there; without it guised builds and the sink says how to get it.
pkg_check_modules(PIPEWIRE IMPORTED_TARGET libpipewire-0.3)

include(GNUInstallDirs)
set(GUISE_DATADIR "${CMAKE_INSTALL_FULL_DATADIR}/guise")
set(GUISE_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/guise")  # the same, relative to the prefix

add_subdirectory(lib)
add_subdirectory(daemon)
add_subdirectory(tools)
add_subdirectory(models)
# The quality evaluation: only the tests and benchmarks link it.
if(GUISE_BUILD_TESTS OR GUISE_BUILD_BENCH)
  add_subdirectory(eval)
endif()

if(GUISE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# Google Benchmark (libbenchmark-dev) is optional: without it the benchmarks are left out.
if(GUISE_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "Google Benchmark not found (Debian: libbenchmark-dev): bench/ is not built")
  endif()
endif()

# Every destination is relative to the prefix (CPack installs under /usr, whatever the
# prefix was), except the conffile in /etc/xdg/guise (packaging/package.cmake).
# The default config, for reference (the conffile is a copy of it):
install(FILES config/guise.toml DESTINATION ${GUISE_INSTALL_DATADIR})
# kmod and systemd read modprobe.d and modules-load.d under /usr/lib too, so the package
# sets v4l2loopback up without a file in /etc; never a multiarch libdir.
install(FILES config/v4l2loopback-guise.conf DESTINATION lib/modprobe.d)
install(FILES config/modules-load-guise.conf DESTINATION lib/modules-load.d RENAME guise.conf)
# systemd looks for user units in lib/systemd/user, never in a multiarch libdir: take the
# directory systemd itself names (systemd.pc, package systemd), relative to our prefix.
pkg_get_variable(GUISE_SYSTEMD_USER_UNIT_DIR systemd systemduserunitdir)
if(GUISE_SYSTEMD_USER_UNIT_DIR MATCHES "^/usr/(.*)")
  set(GUISE_SYSTEMD_USER_UNIT_DIR "${CMAKE_MATCH_1}")
else()
  set(GUISE_SYSTEMD_USER_UNIT_DIR "lib/systemd/user")
endif()
install(FILES systemd/guised.service systemd/guised.socket DESTINATION ${GUISE_SYSTEMD_USER_UNIT_DIR})
install(FILES config/guisectl.bash-completion DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
        RENAME guisectl)
# Man pages (compressed), Debian copyright and changelog, the conffile, CPack DEB.
include(${PROJECT_SOURCE_DIR}/packaging/package.cmake)
