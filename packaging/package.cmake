# The Debian package: `scripts/package` (CPack's DEB generator) turns an install of this
# tree under /usr into build/guise_<version>_amd64.deb (docs/packaging.md). Included at the
# end of the top-level CMakeLists.txt, after every install() rule.

# The Debian changelog's newest entry must be this version: project(VERSION) is the one
# place a version is set; the changelog records it.
file(STRINGS ${CMAKE_CURRENT_LIST_DIR}/changelog guise_changelog_top LIMIT_COUNT 1)
if(NOT guise_changelog_top MATCHES "^guise \\(${PROJECT_VERSION}\\) ")
  message(FATAL_ERROR "packaging/changelog: its first entry is '${guise_changelog_top}', "
                      "but project(VERSION) in CMakeLists.txt is ${PROJECT_VERSION}; add an "
                      "entry 'guise (${PROJECT_VERSION}) ...' at the top (dch -v ${PROJECT_VERSION})")
endif()

# Man pages and the changelog go in compressed (Debian policy 12.1, 12.7), with gzip -n so
# the package is the same byte for byte from one build to the next. The installed man
# pages carry this version in their title line, whatever the source says.
set(guise_pkgdoc ${CMAKE_BINARY_DIR}/packaging)
set(guise_pkgdoc_files)
foreach(page guised.1 guisectl.1)
  add_custom_command(
    OUTPUT ${guise_pkgdoc}/${page}.gz
    COMMAND ${CMAKE_COMMAND} -E make_directory ${guise_pkgdoc}
    COMMAND sh -c "sed '1s/\"guise [^\"]*\"/\"guise ${PROJECT_VERSION}\"/' \"$1\" | gzip -9n >\"$2\""
            sh ${PROJECT_SOURCE_DIR}/docs/man/${page} ${guise_pkgdoc}/${page}.gz
    DEPENDS ${PROJECT_SOURCE_DIR}/docs/man/${page}
    COMMENT "Compressing man page ${page}" VERBATIM)
  list(APPEND guise_pkgdoc_files ${guise_pkgdoc}/${page}.gz)
endforeach()
add_custom_command(
  OUTPUT ${guise_pkgdoc}/changelog.gz
  COMMAND ${CMAKE_COMMAND} -E make_directory ${guise_pkgdoc}
  COMMAND sh -c "gzip -9n <\"$1\" >\"$2\"" sh ${CMAKE_CURRENT_LIST_DIR}/changelog
          ${guise_pkgdoc}/changelog.gz
  DEPENDS ${CMAKE_CURRENT_LIST_DIR}/changelog
  COMMENT "Compressing the Debian changelog" VERBATIM)
list(APPEND guise_pkgdoc_files ${guise_pkgdoc}/changelog.gz)
add_custom_target(guise_package_docs ALL DEPENDS ${guise_pkgdoc_files})

install(FILES ${guise_pkgdoc}/guised.1.gz ${guise_pkgdoc}/guisectl.1.gz
        DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${CMAKE_CURRENT_LIST_DIR}/copyright ${guise_pkgdoc}/changelog.gz
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/guise)

# The conffile: /etc/xdg/guise/guise.toml for an install under /usr (the package), else
# the configured sysconfdir's xdg/guise (e.g. /usr/local/etc/xdg/guise), which guised
# searches too (lib/config). The prefix is only known at install time: CPack installs
# this tree under /usr whatever it was configured for.
install(CODE "
  if(CMAKE_INSTALL_PREFIX STREQUAL \"/usr\")
    set(guise_etc /etc)
  elseif(CMAKE_INSTALL_PREFIX STREQUAL \"${CMAKE_INSTALL_PREFIX}\")
    set(guise_etc \"${CMAKE_INSTALL_FULL_SYSCONFDIR}\")
  else()
    set(guise_etc \"\${CMAKE_INSTALL_PREFIX}/etc\")
  endif()
  file(INSTALL DESTINATION \"\${guise_etc}/xdg/guise\" TYPE FILE
       FILES \"${PROJECT_SOURCE_DIR}/config/guise.toml\")
")

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME guise)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "the guise authors")
set(CPACK_PACKAGE_CONTACT "guise maintainers <maintainers@users.noreply.guise.example>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
# The extended description: lines under 80 columns (lintian), no double quotes (CPack's
# control writer mangles them).
set(CPACK_PACKAGE_DESCRIPTION
    "guised reads the webcam, tracks the face (68 landmarks, head pose, gaze,
mouth) and animates a still avatar image with those expressions. It writes
the avatar to a v4l2loopback device, which video-call applications offer as
the camera named guise. No camera pixel ever reaches the output: when
tracking fails or the camera stalls, the avatar holds its neutral pose.
guisectl controls the running daemon, imports and annotates avatars and
replays clips offline.")
# Installed under /usr through DESTDIR, so that /etc/xdg/guise lands in the package too.
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# Libraries: dpkg-shlibdeps computes them from the binaries. What it cannot see: the
# landmark model (data, read at run time) and /bin/kill, which guised.service's
# ExecReload= runs (procps; a minimal Debian system lacks it).
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libdlib-data, procps")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "v4l2loopback-dkms, pipewire")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_LIST_DIR}/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
