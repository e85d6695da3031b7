# Shared test helpers: data paths, numerical Jacobians, Eigen matchers.
add_library(nerfvins_testkit STATIC testkit.cc)
add_library(NerfVins::testkit ALIAS nerfvins_testkit)
target_include_directories(nerfvins_testkit PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(nerfvins_testkit PUBLIC Eigen3::Eigen GTest::gtest)
target_compile_definitions(nerfvins_testkit PRIVATE
  NERFVINS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  NERFVINS_BUILD_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  NERFVINS_BUILD_PLUGIN_DIR="${NERFVINS_PLUGIN_OUTPUT_DIR}")

# Contract test kit for plugins (plugin_contract.h): checks the C ABI rules
# on any renderer/descriptor .so. Link NerfVins::plugin_contract.
add_library(nerfvins_plugin_contract STATIC plugin_contract.cc)
add_library(NerfVins::plugin_contract ALIAS nerfvins_plugin_contract)
target_link_libraries(nerfvins_plugin_contract PUBLIC NerfVins::testkit NerfVins::sdk PRIVATE ${CMAKE_DL_LIBS})
