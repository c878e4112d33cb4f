find_package(GTest REQUIRED)
include(GoogleTest)

# Shell and e2e tests find the source tree and the build tree through the environment.
set(GUISE_TEST_ENV_PLAIN GUISE_SOURCE_DIR=${PROJECT_SOURCE_DIR} GUISE_BUILD_DIR=${PROJECT_BINARY_DIR})
# guise_test_binary(NAME LABEL SOURCES LIBS): one gtest program, its tests labelled LABEL.
function(guise_test_binary name label sources libs)
  add_executable(${name} ${sources})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/data.cpp)
  target_link_libraries(${name} PRIVATE ${libs} GTest::gtest_main GTest::gmock)
  # The trees are compiled in (the environment's GUISE_SOURCE_DIR and GUISE_BUILD_DIR
  # still win): gtest_discover_tests writes a list-valued ENVIRONMENT as separate
  # arguments, which shifted every property after it.
  target_compile_definitions(${name} PRIVATE GUISE_TEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             GUISE_TEST_BUILD_DIR="${PROJECT_BINARY_DIR}")
  # GTEST_SKIP() (a device or service this machine lacks) shows as "Skipped" in ctest.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES SKIP_RETURN_CODE 77
                                  FIXTURES_REQUIRED guise_devices LABELS ${label}
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

# guise_tests(STAGE libs...): the folder's *_test.cpp make guise_STAGE_test (label unit);
# its *_slow_test.cpp (whole-clip quality and photo runs, ground-truth mattes) make
# guise_STAGE_slow_test (label slow), which `scripts/test --quick` leaves out.
function(guise_tests stage)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cpp)
  set(slow ${sources})
  list(FILTER slow INCLUDE REGEX "_slow_test\\.cpp$")
  list(FILTER sources EXCLUDE REGEX "_slow_test\\.cpp$")
  if(sources)
    guise_test_binary(guise_${stage}_test unit "${sources}" "${ARGN}")
  endif()
  if(slow)
    guise_test_binary(guise_${stage}_slow_test slow "${slow}" "${ARGN}")
  endif()
endfunction()

guise_tests(core guise_core opencv_imgcodecs)
guise_tests(config guise_config)
guise_tests(io guise_io opencv_imgcodecs)
# The preview sink's tests use its class directly (snapshots, the close button) and, through
# io::open_preview_sink(), the module guised loads (BUILD/lib/guise/modules/guise-preview.so).
target_sources(guise_io_test PRIVATE ${PROJECT_SOURCE_DIR}/lib/preview/preview_sink.cpp)
target_link_libraries(guise_io_test PRIVATE glfw OpenGL::GL)
add_dependencies(guise_io_test guise_preview)
guise_tests(track guise_track guise_training)  # guise_training: the model rebuild tests
guise_tests(avatar guise_avatar)
guise_tests(transfer guise_transfer)
guise_tests(render guise_render guise_training)  # guise_training: the texture basis' rebuild test tracks the clip
guise_tests(ipc guise_ipc)
guise_tests(pipeline guise_pipeline guise_eval)  # guise_eval: the slow quality and photo tests
guise_tests(runtime guise_runtime)

# Whole-program tests (shell, driving the real binaries); see tests/cli/. A
# *_slow_test.sh (whole real-time clips) carries label slow, so `scripts/test --quick`
# and the sanitizer runs leave it out.
file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*_test.sh)
foreach(t ${cli_tests})
  get_filename_component(name ${t} NAME_WE)
  set(label cli)
  if(name MATCHES "_slow_test$")
    set(label slow)
  endif()
  add_test(NAME cli.${name} COMMAND bash ${t})
  set_tests_properties(cli.${name} PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" SKIP_RETURN_CODE 77
                       TIMEOUT 300 LABELS ${label})
endforeach()

# Fuzzers of every parser of untrusted input (clang, libFuzzer, ASan+UBSan), a fixed
# short run each from a committed seed corpus; label `fuzz` (tests/fuzz/fuzz.cmake).
include(${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz.cmake)

# Sanitizer runs (tests/sanitize/run.sh, docs/testing.md): each configures and builds its
# own tree under BUILD/sanitize/ (only guised, guisectl, guisectl-offline and the unit-test
# programs it runs; ccache keeps a rebuild short) and fails on any report. sanitize.asan:
# AddressSanitizer, LeakSanitizer and UBSan over every unit and CLI test; sanitize.tsan:
# ThreadSanitizer over the IPC server, the pipeline and the CLI tests that run the engine.
# The TIMEOUTs cover a build with a cold cache on a loaded machine. They are the longest
# tests (asan ~15 min, tsan ~7 min on a quiet machine, mostly one core each): a high COST
# starts them first, so the rest of the suite runs beside them.
foreach(mode asan tsan)
  add_test(NAME sanitize.${mode} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sanitize/run.sh ${mode})
  set_tests_properties(sanitize.${mode} PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}"
                       TIMEOUT 3600 LABELS sanitize COST 100000)
endforeach()

# End to end: the real v4l2loopback module in a qemu guest (tests/e2e/vm, docs/testing.md),
# and Chromium on the host reading the daemon's y4m through its fake-capture device.
# The guest runs alone: under TCG it needs both cores. The harness's waits are base
# figures times a measured speed factor, counted at most 4 where they bound a whole step
# (tests/e2e/speed.sh, GUISE_VM_MAX_FACTOR); the TIMEOUTs are their sums at factor 4, so
# a run too slow fails with the harness naming the wait that ran out, not ctest's kill.
# e2e.vm: guisectl's replay 120 s, the boot 120 s and the guest test 900 s
# (GUISE_VM_TIMEOUT), each x4, plus ~150 s of staging; e2e.chromium: guised's render
# 120 s and Chromium's 60 + 60 s, x4.
add_test(NAME e2e.vm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e/vm/run ${PROJECT_BINARY_DIR})
set_tests_properties(e2e.vm PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" TIMEOUT 4800
                     RUN_SERIAL TRUE LABELS e2e)
# e2e.uvc: a real uvcvideo webcam in a qemu guest (the UVC gadget over a patched dummy_hcd,
# tests/e2e/uvc): guised's V4L2 and libcamera sources, unplug and re-plug. Skipped (77)
# without qemu, udev or the kernel packages. TIMEOUT: the boot 120 s and the guest test
# 300 s (GUISE_VM_TIMEOUT), each x4, plus staging. RUN_SERIAL, like e2e.vm: its waits
# scale with the guest's speed measured at its start, and a test started beside it later
# (the ASan CLI tests, mmdebstrap, the browsers) slowed it past them (a re-detection under
# TCG took 6.5 s against 8 s allowed; measuring the speed again mid-run measured guised's
# own load, a factor of 5.8-7.9, which would make the bounds meaningless).
add_test(NAME e2e.uvc COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e/uvc/run ${PROJECT_BINARY_DIR})
set_tests_properties(e2e.uvc PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" TIMEOUT 2000
                     RUN_SERIAL TRUE SKIP_RETURN_CODE 77 LABELS e2e)
add_test(NAME e2e.chromium COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e/chromium/run ${PROJECT_BINARY_DIR})
set_tests_properties(e2e.chromium PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" TIMEOUT 1200
                     LABELS e2e)
# The PipeWire camera with real parts on the host (tests/e2e/pipewire/run): a private
# session (D-Bus, pipewire, wireplumber, the camera portal), GStreamer, Chromium and
# Firefox ESR as consumers, faults; ~1 min here. Skipped (77) without the packages. The
# TIMEOUT is its waits at speed factor 4. RUN_SERIAL: its consumer must see >= 29 of 30
# fps, a real-time throughput that a test beside it takes away (beside e2e.deb's
# mmdebstrap, at load 3.3, the consumer got 27.3 fps with no frame lost).
# guise_pw_follow (tests/e2e/pipewire/follow.cpp): the harness's consumer that follows the
# node across guised's restart, which pipewiresrc never does (it sets dont-reconnect).
if(PIPEWIRE_FOUND)
  add_executable(guise_pw_follow e2e/pipewire/follow.cpp)
  target_link_libraries(guise_pw_follow PRIVATE PkgConfig::PIPEWIRE)
endif()
add_test(NAME e2e.pipewire COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e/pipewire/run ${PROJECT_BINARY_DIR})
set_tests_properties(e2e.pipewire PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" TIMEOUT 900
                     RUN_SERIAL TRUE SKIP_RETURN_CODE 77 LABELS e2e)
# The Debian package installed by apt into a fresh Debian 12 root (tests/e2e/deb/run,
# docs/packaging.md): skipped (77) without root, mmdebstrap or the registry. The TIMEOUT
# covers a new day's base root and downloads; a cached run takes a few minutes.
add_test(NAME e2e.deb COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e/deb/run ${PROJECT_BINARY_DIR})
set_tests_properties(e2e.deb PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" TIMEOUT 1200
                     SKIP_RETURN_CODE 77 LABELS e2e)

# /dev/null and /dev/full are still character devices after every other test: a sink that
# renamed a file onto a device (as root) would replace the machine's device node.
add_test(NAME devices.before COMMAND sh -c "test -c /dev/null && test -c /dev/full")
add_test(NAME devices.after_all COMMAND sh -c "test -c /dev/null && test -c /dev/full")
set_tests_properties(devices.before PROPERTIES FIXTURES_SETUP guise_devices LABELS unit)
set_tests_properties(devices.after_all PROPERTIES FIXTURES_CLEANUP guise_devices LABELS unit)
get_property(guise_plain_tests DIRECTORY PROPERTY TESTS)
list(REMOVE_ITEM guise_plain_tests devices.before devices.after_all)
set_tests_properties(${guise_plain_tests} PROPERTIES FIXTURES_REQUIRED guise_devices)
