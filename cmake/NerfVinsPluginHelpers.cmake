# Helper for out-of-tree NerfVins plugins; installed next to NerfVinsConfig.cmake and loaded
# by find_package(NerfVins). (In this tree, plugins use nerfvins_add_plugin from
# NerfVinsHelpers.cmake, which does the same.)
#
#   add_library(my_checker MODULE checker.cc)
#   nerfvins_configure_plugin(my_checker KIND renderer NAME checker)
#
# makes the target a loadable plugin:
#   - the file is libnerfvins_<kind>_<name>.so: the plugin host finds plugins by this name
#     and refuses a file whose name differs from the kind and name the plugin reports;
#   - hidden visibility, so only the entry point nerfvins_plugin_v1 (NV_PLUGIN_EXPORT) is
#     exported and two plugins never clash over inlined C++ symbols;
#   - -Wl,--no-undefined, so a missing symbol fails the link rather than the host's dlopen;
#   - links NerfVins::plugin_sdk (the ABI header and the C++ helpers).
# NAME: lower-case letters, digits and '_' (the host's rule for plugin names).
function(nerfvins_configure_plugin target)
  cmake_parse_arguments(ARG "" "KIND;NAME" "" ${ARGN})
  if(NOT TARGET ${target})
    message(FATAL_ERROR "nerfvins_configure_plugin: '${target}' is not a target")
  endif()
  get_target_property(_type ${target} TYPE)
  if(NOT _type STREQUAL "MODULE_LIBRARY" AND NOT _type STREQUAL "SHARED_LIBRARY")
    message(FATAL_ERROR "nerfvins_configure_plugin(${target}): the target must be a MODULE "
                        "(or SHARED) library, got ${_type}")
  endif()
  if(NOT ARG_KIND STREQUAL "renderer" AND NOT ARG_KIND STREQUAL "descriptor")
    message(FATAL_ERROR "nerfvins_configure_plugin(${target}): KIND must be renderer or "
                        "descriptor, got '${ARG_KIND}'")
  endif()
  if(NOT ARG_NAME MATCHES "^[a-z0-9_]+$")
    message(FATAL_ERROR "nerfvins_configure_plugin(${target}): NAME must be lower-case "
                        "letters, digits and '_', got '${ARG_NAME}'")
  endif()
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME "nerfvins_${ARG_KIND}_${ARG_NAME}"
    SUFFIX ".so"
    C_VISIBILITY_PRESET hidden
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  target_link_libraries(${target} PRIVATE NerfVins::plugin_sdk)
  target_link_options(${target} PRIVATE -Wl,--no-undefined)
endfunction()
