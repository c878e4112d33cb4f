find_package(GTest REQUIRED)
include(GoogleTest)

# guise_tests(STAGE libs...): one test binary per folder of tests/, from its *_test.cpp.
# Tests find the source tree, the build tree and the data cache through the environment.
# (Escaped semicolons: gtest_discover_tests would otherwise split the list and drop all
# but the first variable.)
set(GUISE_TEST_ENV "GUISE_SOURCE_DIR=${PROJECT_SOURCE_DIR}\\;GUISE_BUILD_DIR=${PROJECT_BINARY_DIR}")
set(GUISE_TEST_ENV_PLAIN GUISE_SOURCE_DIR=${PROJECT_SOURCE_DIR} GUISE_BUILD_DIR=${PROJECT_BINARY_DIR})
function(guise_tests stage)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(guise_${stage}_test ${sources})
  target_include_directories(guise_${stage}_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_sources(guise_${stage}_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/data.cpp)
  target_link_libraries(guise_${stage}_test PRIVATE ${ARGN} GTest::gtest_main GTest::gmock)
  # GTEST_SKIP() (a device or service this machine lacks) shows as "Skipped" in ctest.
  gtest_discover_tests(guise_${stage}_test DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV}" SKIP_RETURN_CODE 77
                                  FIXTURES_REQUIRED guise_devices
                                  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

guise_tests(core guise_core opencv_imgcodecs)
guise_tests(config guise_config)
guise_tests(io guise_io opencv_imgcodecs)
guise_tests(track guise_track)
guise_tests(avatar guise_avatar)
guise_tests(transfer guise_transfer)
guise_tests(render guise_render guise_track)  # guise_track: the texture basis' rebuild test tracks the clip
guise_tests(ipc guise_ipc)
guise_tests(pipeline guise_pipeline)

# Whole-program tests (shell, driving the real binaries); see tests/cli/.
file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*_test.sh)
foreach(t ${cli_tests})
  get_filename_component(name ${t} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${t})
  set_tests_properties(cli.${name} PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" SKIP_RETURN_CODE 77
                       TIMEOUT 300)
endforeach()

# Fuzzers of every parser of untrusted input (clang, libFuzzer, ASan+UBSan), a fixed
# short run each from a committed seed corpus; label `fuzz` (tests/fuzz/fuzz.cmake).
include(${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz.cmake)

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
add_test(NAME e2e.chromium COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e/chromium/run ${PROJECT_BINARY_DIR})
set_tests_properties(e2e.chromium PROPERTIES ENVIRONMENT "${GUISE_TEST_ENV_PLAIN}" TIMEOUT 1200
                     LABELS e2e)

# /dev/null and /dev/full are still character devices after every other test: a sink that
# renamed a file onto a device (as root) would replace the machine's device node.
add_test(NAME devices.before COMMAND sh -c "test -c /dev/null && test -c /dev/full")
add_test(NAME devices.after_all COMMAND sh -c "test -c /dev/null && test -c /dev/full")
set_tests_properties(devices.before PROPERTIES FIXTURES_SETUP guise_devices LABELS unit)
set_tests_properties(devices.after_all PROPERTIES FIXTURES_CLEANUP guise_devices LABELS unit)
get_property(guise_plain_tests DIRECTORY PROPERTY TESTS)
list(REMOVE_ITEM guise_plain_tests devices.before devices.after_all)
set_tests_properties(${guise_plain_tests} PROPERTIES FIXTURES_REQUIRED guise_devices)
