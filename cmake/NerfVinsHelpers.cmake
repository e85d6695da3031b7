# Small helpers so every module declares itself the same way.

# nerfvins_add_library(<name> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# Creates a static (PIC) library nerfvins_<name> with alias NerfVins::<name>.
# Include paths are rooted at the repository so includes read
# "nerfvins/sdk/lie.h".
function(nerfvins_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(nerfvins_${name} STATIC ${ARG_SOURCES})
  add_library(NerfVins::${name} ALIAS nerfvins_${name})
  target_include_directories(nerfvins_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/nerfvins>)
  target_link_libraries(nerfvins_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

# nerfvins_add_executable(<name> SOURCES ... [DEPS ...])
# Executables land in build/bin and find plugins at $ORIGIN/../lib/nerfvins/plugins.
function(nerfvins_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  set_property(GLOBAL APPEND PROPERTY NERFVINS_SHIPPED_TARGETS ${name})
endfunction()

# nerfvins_add_plugin(<kind>_<short> SOURCES ... [DEPS ...] [NO_INSTALL])
# Builds libnerfvins_<kind>_<short>.so with hidden visibility into
# build/lib/nerfvins/plugins. Only the extern "C" entry point is exported.
# NO_INSTALL: build only (test plugins, e.g. plugins/testing).
function(nerfvins_add_plugin name)
  cmake_parse_arguments(ARG "NO_INSTALL" "" "SOURCES;DEPS" ${ARGN})
  add_library(nerfvins_${name} MODULE ${ARG_SOURCES})
  set_target_properties(nerfvins_${name} PROPERTIES
    PREFIX "lib"
    C_VISIBILITY_PRESET hidden
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${NERFVINS_PLUGIN_OUTPUT_DIR})
  target_link_libraries(nerfvins_${name} PRIVATE NerfVins::sdk ${ARG_DEPS})
  target_link_options(nerfvins_${name} PRIVATE -Wl,--no-undefined)
  if(NOT ARG_NO_INSTALL)
    install(TARGETS nerfvins_${name} LIBRARY DESTINATION ${NERFVINS_PLUGIN_INSTALL_DIR})
    set_property(GLOBAL APPEND PROPERTY NERFVINS_SHIPPED_TARGETS nerfvins_${name})
  endif()
endfunction()

# nerfvins_add_test(<name> SOURCES ... [DEPS ...] [LABELS ...] [TIMEOUT s])
# A GoogleTest binary registered with ctest (one ctest entry per TEST()).
# Paths (source, shared data, plugin and bin dirs) come from NerfVins::testkit.
# Labels: unit | integration | e2e, plus "slow" for long accuracy runs that CI
# skips (ctest -LE slow) and benchmarks run in full.
function(nerfvins_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT NERFVINS_BUILD_TESTS)
    return()
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} NerfVins::testkit GTest::gtest GTest::gtest_main)
  # gtest_discover_tests splits list-valued PROPERTIES (`LABELS unit slow`
  # would reach ctest as `unit` plus a stray property `slow`), so the labels
  # are set by a second include file that runs after the discovered tests are
  # added, from the list the discovery defines (<name>_TESTS). The executable's
  # name prefixes every test name, so two executables built from one source
  # (a quick and a slow variant) never share a ctest name.
  gtest_discover_tests(${name}
    TEST_PREFIX "${name}."
    DISCOVERY_TIMEOUT 60
    PROPERTIES
      TIMEOUT ${ARG_TIMEOUT}
      SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  set(_nv_labels_file "${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake")
  file(WRITE "${_nv_labels_file}"
    "if(DEFINED ${name}_TESTS)\n"
    "  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${ARG_LABELS}\")\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${_nv_labels_file}")
endfunction()
include(${CMAKE_CURRENT_LIST_DIR}/subdirs.cmake)

# nerfvins_add_bench(<name> SOURCES ... [DEPS ...])
# A Google Benchmark binary in build/bin (not run by ctest).
function(nerfvins_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  if(NOT NERFVINS_BUILD_BENCH)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
endfunction()
