# dlopen + ABI checks + adapters from plugins to the estimator's interfaces.
nerfvins_add_library(plugin_host
  SOURCES plugin_host.cc adapters.cc conversions.cc
  PUBLIC_DEPS NerfVins::estimator_interfaces NerfVins::sdk
  PRIVATE_DEPS yaml-cpp ${CMAKE_DL_LIBS})

nerfvins_add_test(plugin_host_conversions_test
  SOURCES conversions_test.cc
  DEPS NerfVins::plugin_host)

# Loads the real plugins (renderer_mesh + the broken ones in plugins/testing).
nerfvins_add_test(plugin_host_test
  SOURCES plugin_host_test.cc
  DEPS NerfVins::plugin_host NerfVins::plugin_contract yaml-cpp ${CMAKE_DL_LIBS}
  LABELS integration)
# (plugins/renderer_mesh and plugins/testing add themselves as build dependencies.)
