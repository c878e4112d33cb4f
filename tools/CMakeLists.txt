# guisectl: one executable; each tools/guisectl/*.cpp adds a subcommand (GUISE_COMMAND).
file(GLOB guisectl_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/guisectl/*.cpp)
add_executable(guisectl ${guisectl_sources})
find_package(OpenGL REQUIRED)
# `guisectl annotate` opens a GLFW window and shows its picture with legacy GL 2.1 calls.
target_link_libraries(guisectl PRIVATE guise_pipeline guise_ipc CLI11::CLI11 glfw OpenGL::GL)
target_compile_definitions(guisectl PRIVATE GUISE_VERSION="${PROJECT_VERSION}")
install(TARGETS guisectl DESTINATION ${CMAKE_INSTALL_BINDIR})
