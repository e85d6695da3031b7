# Install rules of the whole package (`cmake --install <build> --prefix <p>`).
#
# Included once from the top-level CMakeLists.txt, right after
# NerfVinsHelpers.cmake. The helpers already install what each module
# declares:
#   nerfvins_add_executable  -> <p>/bin/<tool>
#   nerfvins_add_plugin      -> <p>/lib/nerfvins/plugins/libnerfvins_<kind>_<name>.so
#   plugins/sdk              -> <p>/include/nerfvins/{plugin_abi.h,plugin_helpers.hpp,sdk/*.h}
#                               (the C ABI, the helpers, the C++ core incl. map_folder.h)
#   proto/                   -> <p>/share/nerfvins/proto/nerfvins/v1/*.proto
#   client/                  -> <p>/include/nerfvins/{client.h,client_proto.h}
# This file adds, at the end of the top-level directory (the targets exist then):
#   config/                  -> <p>/share/nerfvins/config (server and estimator presets)
#   NerfVins::proto          -> <p>/lib/libnerfvins_proto.a + <p>/include/nerfvins/generated/
#   NerfVins::client         -> <p>/lib/libnerfvins_client.a + the two static libraries it
#                               links (libnerfvins_service_convert.a, libnerfvins_sensor.a)
#   the CMake package        -> <p>/lib/cmake/NerfVins/ (NerfVinsConfig.cmake, version file,
#                               NerfVinsTargets.cmake = NerfVins::plugin_sdk (the static
#                               SDK library <p>/lib/libnerfvins_sdk.a),
#                               NerfVinsProtoTargets.cmake = NerfVins::proto,
#                               NerfVinsClientTargets.cmake = NerfVins::client,
#                               NerfVinsPluginHelpers.cmake = nerfvins_configure_plugin())
# so that `find_package(NerfVins)` works for out-of-tree plugins and client apps
# (docs/PLUGINS.md, examples/plugin_minimal, examples/client_minimal, tests/install).

include(CMakePackageConfigHelpers)

# The plugin host's default search directory is <dir of the executable>/../lib/nerfvins/plugins
# (server/plugin_host/plugin_host.h), so installed plugins must sit exactly there relative to
# the installed binaries. GNUInstallDirs gives CMAKE_INSTALL_LIBDIR = lib/<multiarch> for the
# prefix /usr on Debian, which the host would not search: derive the plugin folder from the
# binary folder instead of the library folder.
cmake_path(SET _nerfvins_plugin_dir NORMALIZE "${CMAKE_INSTALL_BINDIR}/../lib/nerfvins/plugins")
if(NOT NERFVINS_PLUGIN_INSTALL_DIR STREQUAL _nerfvins_plugin_dir)
  message(STATUS "NerfVins: plugins install to ${_nerfvins_plugin_dir} (where the plugin host "
                 "looks, <bindir>/../lib/nerfvins/plugins), not ${NERFVINS_PLUGIN_INSTALL_DIR}")
  set(NERFVINS_PLUGIN_INSTALL_DIR ${_nerfvins_plugin_dir})
endif()
unset(_nerfvins_plugin_dir)

set(NERFVINS_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/NerfVins
    CACHE STRING "Where the NerfVins CMake package files are installed (relative to the prefix)")
set(NERFVINS_CONFIG_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/nerfvins/config)
set(NERFVINS_PROTO_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/nerfvins/proto)

function(_nerfvins_install_package)
  # --- Plugin SDK: the ABI headers and the static SDK core library ------------------------
  if(NOT TARGET nerfvins_sdk)
    message(FATAL_ERROR "NerfVinsInstall.cmake: target nerfvins_sdk (plugins/sdk) is missing")
  endif()
  # In-tree spelling of the exported name, so code in this tree and out-of-tree plugins can
  # both link NerfVins::plugin_sdk (NerfVins::sdk stays the in-tree name).
  add_library(NerfVins::plugin_sdk ALIAS nerfvins_sdk)
  set_target_properties(nerfvins_sdk PROPERTIES EXPORT_NAME plugin_sdk)
  install(TARGETS nerfvins_sdk EXPORT NerfVinsTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT NerfVinsTargets
    NAMESPACE NerfVins::
    FILE NerfVinsTargets.cmake
    DESTINATION ${NERFVINS_CMAKE_INSTALL_DIR})

  # --- Client API: the generated messages + gRPC stubs as a static library ----------------
  # Its include directory (INSTALL_INTERFACE) is include/nerfvins/generated, so clients
  # write #include "nerfvins/v1/localization.grpc.pb.h" as in this tree.
  set(_have_proto FALSE)
  if(TARGET nerfvins_proto)
    set(_have_proto TRUE)
    set_target_properties(nerfvins_proto PROPERTIES EXPORT_NAME proto)
    install(TARGETS nerfvins_proto EXPORT NerfVinsProtoTargets
      ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(DIRECTORY ${PROJECT_BINARY_DIR}/generated/nerfvins
      DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/nerfvins/generated
      FILES_MATCHING PATTERN "*.pb.h")
    install(EXPORT NerfVinsProtoTargets
      NAMESPACE NerfVins::
      FILE NerfVinsProtoTargets.cmake
      DESTINATION ${NERFVINS_CMAKE_INSTALL_DIR})
  endif()

  # --- Client library: NerfVins::client (nerfvins/client.h, nerfvins/client_proto.h) --------
  # Its headers are installed by client/CMakeLists.txt. It is static, so what it links
  # privately comes with it as link-only targets without headers: the proto <-> library
  # conversions it shares with the server (nerfvins_service_convert) and the sensor module
  # they build on (nerfvins_sensor). The system packages it links (gRPC, Protobuf, OpenCV
  # core/imgproc/imgcodecs) are found by NerfVinsConfig.cmake.
  set(_have_client FALSE)
  if(_have_proto AND TARGET nerfvins_client)
    set(_have_client TRUE)
    set_target_properties(nerfvins_client PROPERTIES EXPORT_NAME client)
    set_target_properties(nerfvins_service_convert PROPERTIES EXPORT_NAME internal_service_convert)
    set_target_properties(nerfvins_sensor PROPERTIES EXPORT_NAME internal_sensor)
    install(TARGETS nerfvins_client nerfvins_service_convert nerfvins_sensor
      EXPORT NerfVinsClientTargets
      ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(EXPORT NerfVinsClientTargets
      NAMESPACE NerfVins::
      FILE NerfVinsClientTargets.cmake
      DESTINATION ${NERFVINS_CMAKE_INSTALL_DIR})
  endif()

  # --- Config presets (relative paths inside them are relative to their folder) -----------
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/
    DESTINATION ${NERFVINS_CONFIG_INSTALL_DIR}
    FILES_MATCHING PATTERN "*.yaml" PATTERN "*.example.txt")

  # --- The package files --------------------------------------------------------------------
  set(NERFVINS_PACKAGE_HAVE_PROTO ${_have_proto})
  set(NERFVINS_PACKAGE_HAVE_CLIENT ${_have_client})
  configure_package_config_file(
    ${PROJECT_SOURCE_DIR}/cmake/NerfVinsConfig.cmake.in
    ${PROJECT_BINARY_DIR}/package/NerfVinsConfig.cmake
    INSTALL_DESTINATION ${NERFVINS_CMAKE_INSTALL_DIR}
    PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_BINDIR NERFVINS_PLUGIN_INSTALL_DIR
              NERFVINS_CONFIG_INSTALL_DIR NERFVINS_PROTO_INSTALL_DIR)
  # 0.x: a minor release may break the package; the plugin ABI has its own version
  # (NV_ABI_MAJOR / NV_ABI_MINOR in plugin_abi.h), checked by the host when it loads a plugin.
  write_basic_package_version_file(
    ${PROJECT_BINARY_DIR}/package/NerfVinsConfigVersion.cmake
    VERSION ${PROJECT_VERSION}
    COMPATIBILITY SameMinorVersion)
  install(FILES
    ${PROJECT_BINARY_DIR}/package/NerfVinsConfig.cmake
    ${PROJECT_BINARY_DIR}/package/NerfVinsConfigVersion.cmake
    ${PROJECT_SOURCE_DIR}/cmake/NerfVinsPluginHelpers.cmake
    DESTINATION ${NERFVINS_CMAKE_INSTALL_DIR})
endfunction()

cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL _nerfvins_install_package)
