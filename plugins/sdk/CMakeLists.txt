# The plugin SDK: a C ABI header (+ header-only C++ helpers for plugin authors).
add_library(nerfvins_sdk INTERFACE)
add_library(NerfVins::sdk ALIAS nerfvins_sdk)
target_include_directories(nerfvins_sdk INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
install(DIRECTORY include/nerfvins DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# Unit test of the header-only helpers (nerfvins/plugin_helpers.hpp).
nerfvins_add_test(sdk_plugin_helpers_test SOURCES plugin_helpers_test.cc DEPS NerfVins::sdk Threads::Threads)
