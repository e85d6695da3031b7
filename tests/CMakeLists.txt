nerfvins_add_subdirs(testkit integration e2e security)
nerfvins_add_subdirs(install)  # the installed package + out-of-tree plugin example (h13)

# Every tracked C/C++ file matches .clang-format (CI fails on one that does not).
if(NERFVINS_BUILD_TESTS)
  find_program(NERFVINS_CLANG_FORMAT clang-format)
  if(NERFVINS_CLANG_FORMAT)
    add_test(NAME format_check COMMAND ${PROJECT_SOURCE_DIR}/tools/scripts/check_format.sh)
    set_tests_properties(format_check PROPERTIES LABELS "unit"
      ENVIRONMENT "CLANG_FORMAT=${NERFVINS_CLANG_FORMAT}")
  else()
    message(WARNING "clang-format not found: the format_check test is not registered "
                    "(apt-get install clang-format)")
  endif()
endif()
