# The installed package: `cmake --install` of this build into a scratch prefix,
# examples/plugin_minimal and examples/client_minimal built out of tree against
# it (find_package(NerfVins), COMPONENTS client for the clients), the example
# plugins loaded from the prefix through the contract kit and the real plugin
# host, and the installed server on loopback queried and streamed to by the
# example clients (install_plugin_example_test.cc). Label `install` (+ integration):
# it compiles two small projects (four files, ~40 s on 2 cores).
#   ctest -L install
# Needs the whole tree built (cmake --install copies every installed target).
if(NOT NERFVINS_BUILD_TESTS)
  return()
endif()
# Every test of this folder (the fixture and the discovered TEST()s) gets both labels.
# (gtest_discover_tests cannot pass a list-valued LABELS property itself.)
set_property(DIRECTORY PROPERTY LABELS integration install)

set(_work ${CMAKE_CURRENT_BINARY_DIR}/work)

# Fixture: install + out-of-tree build of the example.
add_test(NAME install_sdk_example_build
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${CMAKE_BINARY_DIR}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${_work}
    -DGENERATOR=${CMAKE_GENERATOR}
    -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install_and_build_example.cmake)
set_tests_properties(install_sdk_example_build PROPERTIES
  FIXTURES_SETUP nerfvins_install_tree
  TIMEOUT 600
  # One install tree at a time (the prefix is shared by the tests below).
  RESOURCE_LOCK nerfvins_install_tree)

# The checks, one ctest entry per TEST(); each requires the fixture.
add_executable(install_plugin_example_test install_plugin_example_test.cc)
target_link_libraries(install_plugin_example_test PRIVATE
  NerfVins::plugin_host NerfVins::plugin_contract NerfVins::sdk NerfVins::testkit
  GTest::gtest GTest::gtest_main)
gtest_discover_tests(install_plugin_example_test
  DISCOVERY_TIMEOUT 60
  PROPERTIES
    TIMEOUT 300
    FIXTURES_REQUIRED nerfvins_install_tree
    RESOURCE_LOCK nerfvins_install_tree
    # One variable only: gtest_discover_tests cannot pass list-valued properties.
    ENVIRONMENT "NERFVINS_TEST_INSTALL_WORK=${_work}"
    SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
