# A minimal out-of-tree NeRF-VINS plugin project: one renderer and one
# descriptor plugin built against an installed NerfVins (docs/PLUGINS.md).
#
#   cmake --install <nerfvins-build> --prefix $HOME/nerfvins
#   cmake -S examples/plugin_minimal -B build-example -DCMAKE_PREFIX_PATH=$HOME/nerfvins
#   cmake --build build-example
#   cmake --install build-example --prefix $HOME/nerfvins   # into <prefix>/lib/nerfvins/plugins
#
# Installed into the NerfVins prefix, the installed tools find the plugins by
# name (nerfvins-map build --renderer checker, server config
# `default_descriptor: patch`). Installed elsewhere, add the folder to
# NERFVINS_PLUGIN_PATH or to the server config's plugins.search_dirs.
cmake_minimum_required(VERSION 3.16)
project(nerfvins_plugin_minimal VERSION 1.0.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# NerfVins::plugin_sdk (the C ABI + C++ helpers) and nerfvins_configure_plugin().
find_package(NerfVins 0.1 REQUIRED)
# The plugins parse their YAML options with yaml-cpp (Debian: libyaml-cpp-dev).
find_package(yaml-cpp REQUIRED)

# The plugin host searches <bin>/../lib/nerfvins/plugins of the installed tools:
# keep that layout under this project's install prefix too.
set(NERFVINS_PLUGIN_INSTALL_DIR "lib/nerfvins/plugins" CACHE STRING
    "Where the plugins are installed, relative to CMAKE_INSTALL_PREFIX")

foreach(_plugin renderer_checker descriptor_patch)
  string(REPLACE "_" ";" _parts ${_plugin})
  list(GET _parts 0 _kind)
  list(GET _parts 1 _name)
  add_library(${_plugin} MODULE ${_plugin}.cc)
  # -> lib${_plugin}.so named libnerfvins_<kind>_<name>.so, hidden visibility,
  #    --no-undefined, linked to NerfVins::plugin_sdk.
  nerfvins_configure_plugin(${_plugin} KIND ${_kind} NAME ${_name})
  target_link_libraries(${_plugin} PRIVATE yaml-cpp)
  target_compile_options(${_plugin} PRIVATE -Wall -Wextra)
  install(TARGETS ${_plugin} LIBRARY DESTINATION ${NERFVINS_PLUGIN_INSTALL_DIR})
endforeach()
