# The plugin SDK: a C ABI header (+ header-only C++ helpers for plugin authors).
add_library(nerfvins_sdk INTERFACE)
add_library(NerfVins::sdk ALIAS nerfvins_sdk)
target_include_directories(nerfvins_sdk INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
install(DIRECTORY include/nerfvins DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
