# guisectl, the one command users run, is two programs (tools/guisectl/offline.hpp):
#   guisectl          the control client: main.cpp and the control commands; it links the
#                     protocol only (no tracking, rendering, dlib, OpenGL or GLFW), so it
#                     starts at once;
#   guisectl-offline  the offline tools (replay, track, annotate) over the whole stack,
#                     installed in ${libexecdir}/guise; guisectl runs it for those commands.
# Each tools/guisectl/*_command(s).cpp adds subcommands to the program it is listed in.
set(dir ${CMAKE_CURRENT_SOURCE_DIR}/guisectl)
add_executable(guisectl ${dir}/main.cpp ${dir}/control_commands.cpp ${dir}/offline_dispatch.cpp)
target_link_libraries(guisectl PRIVATE guise_ipc CLI11::CLI11)
set(GUISE_OFFLINE_TOOL "${CMAKE_INSTALL_FULL_LIBEXECDIR}/guise/guisectl-offline")
target_compile_definitions(guisectl PRIVATE GUISE_VERSION="${PROJECT_VERSION}"
                           GUISE_CONTROL_CLIENT=1 GUISE_OFFLINE_TOOL="${GUISE_OFFLINE_TOOL}")

add_executable(guisectl-offline ${dir}/main.cpp ${dir}/replay_command.cpp
               ${dir}/track_command.cpp ${dir}/annotate_command.cpp)
# `guisectl annotate` opens a GLFW window and shows its picture with legacy GL 2.1 calls.
target_link_libraries(guisectl-offline PRIVATE guise_pipeline guise_ipc CLI11::CLI11 glfw OpenGL::GL)
target_compile_definitions(guisectl-offline PRIVATE GUISE_VERSION="${PROJECT_VERSION}")
# guisectl finds guisectl-offline beside itself in the build tree.
add_dependencies(guisectl guisectl-offline)

install(TARGETS guisectl DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS guisectl-offline DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/guise)
