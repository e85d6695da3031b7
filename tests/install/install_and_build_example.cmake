# ctest fixture (cmake -P): install this build into a fresh prefix, then
# configure, build and install examples/plugin_minimal out of tree against it
# with find_package(NerfVins), into the same prefix, and build
# examples/client_minimal against it (find_package(NerfVins COMPONENTS client):
# the installed client library, its headers and the SDK types they use).
# Fails with the step named and the tail of its output.
#
#   cmake -DBUILD_DIR=<build> -DSOURCE_DIR=<repo> -DWORK_DIR=<scratch>
#         -DGENERATOR=<generator> -DCXX_COMPILER=<c++> -P install_and_build_example.cmake
# Result: <WORK_DIR>/prefix (the install tree + the example's plugins in
# <prefix>/lib/nerfvins/plugins), <WORK_DIR>/example-build,
# <WORK_DIR>/client-build/nerfvins-example-{status,stream}, logs in <WORK_DIR>/*.log.
cmake_minimum_required(VERSION 3.25)
foreach(_var BUILD_DIR SOURCE_DIR WORK_DIR GENERATOR CXX_COMPILER)
  if(NOT DEFINED ${_var} OR "${${_var}}" STREQUAL "")
    message(FATAL_ERROR "install_and_build_example.cmake: -D${_var}=... is required")
  endif()
endforeach()

set(_prefix ${WORK_DIR}/prefix)
set(_example_src ${SOURCE_DIR}/examples/plugin_minimal)
set(_example_build ${WORK_DIR}/example-build)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})

# Runs one step; on failure names it, shows the tail of its log and stops.
function(run_step name hint)
  set(_log ${WORK_DIR}/${name}.log)
  list(JOIN ARGN " " _command_line)
  message(STATUS "[${name}] ${_command_line}")
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE _rc OUTPUT_FILE ${_log} ERROR_FILE ${_log}.err)
  file(READ ${_log} _out)
  file(READ ${_log}.err _err)
  file(WRITE ${_log} "${_out}${_err}")
  file(REMOVE ${_log}.err)
  if(NOT _rc EQUAL 0)
    string(LENGTH "${_out}${_err}" _len)
    set(_tail "${_out}${_err}")
    if(_len GREATER 6000)
      math(EXPR _from "${_len} - 6000")
      string(SUBSTRING "${_tail}" ${_from} 6000 _tail)
    endif()
    message(FATAL_ERROR "step '${name}' failed (exit ${_rc}); ${hint}\nlog: ${_log}\n"
                        "--- last output ---\n${_tail}")
  endif()
endfunction()

run_step(install "the whole tree must be built first (ninja -C ${BUILD_DIR})"
  ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${_prefix})

# Only the prefix is offered to find_package (no package registries), and
# warnings are errors: the example must build cleanly against the installed SDK.
run_step(example_configure "find_package(NerfVins) against ${_prefix}"
  ${CMAKE_COMMAND} -S ${_example_src} -B ${_example_build} -G ${GENERATOR}
    -DCMAKE_BUILD_TYPE=Release
    -DCMAKE_CXX_COMPILER=${CXX_COMPILER}
    -DCMAKE_PREFIX_PATH=${_prefix}
    -DCMAKE_INSTALL_PREFIX=${_prefix}
    -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
    -DCMAKE_FIND_USE_SYSTEM_PACKAGE_REGISTRY=OFF
    -DCMAKE_COMPILE_WARNING_AS_ERROR=ON)

# The package that was found must be the one just installed.
function(expect_installed_package build_dir)
  file(STRINGS ${build_dir}/CMakeCache.txt _found REGEX "^NerfVins_DIR:")
  string(REGEX REPLACE "^NerfVins_DIR:[A-Z]+=" "" _found "${_found}")
  file(REAL_PATH "${_found}" _found_real)
  file(REAL_PATH "${_prefix}/lib/cmake/NerfVins" _expected_real)
  if(NOT _found_real STREQUAL _expected_real)
    message(FATAL_ERROR "${build_dir}: find_package(NerfVins) found '${_found}', expected "
                        "'${_expected_real}'")
  endif()
endfunction()
expect_installed_package(${_example_build})

run_step(example_build "compiling examples/plugin_minimal"
  ${CMAKE_COMMAND} --build ${_example_build} --parallel 2)
run_step(example_install "installing the example's plugins into ${_prefix}"
  ${CMAKE_COMMAND} --install ${_example_build})

foreach(_so libnerfvins_renderer_checker.so libnerfvins_descriptor_patch.so)
  if(NOT EXISTS ${_prefix}/lib/nerfvins/plugins/${_so})
    message(FATAL_ERROR "the example install did not produce ${_prefix}/lib/nerfvins/plugins/${_so}")
  endif()
endforeach()
# The client examples: find_package(NerfVins COMPONENTS client), the installed client library.
set(_client_build ${WORK_DIR}/client-build)
run_step(client_configure "find_package(NerfVins COMPONENTS client) against ${_prefix}"
  ${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/client_minimal -B ${_client_build} -G ${GENERATOR}
    -DCMAKE_BUILD_TYPE=Release
    -DCMAKE_CXX_COMPILER=${CXX_COMPILER}
    -DCMAKE_PREFIX_PATH=${_prefix}
    -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
    -DCMAKE_FIND_USE_SYSTEM_PACKAGE_REGISTRY=OFF
    -DCMAKE_COMPILE_WARNING_AS_ERROR=ON)
expect_installed_package(${_client_build})
run_step(client_build "compiling examples/client_minimal against the installed client library"
  ${CMAKE_COMMAND} --build ${_client_build} --parallel 2)
foreach(_exe nerfvins-example-status nerfvins-example-stream)
  if(NOT EXISTS ${_client_build}/${_exe})
    message(FATAL_ERROR "the client example did not produce ${_client_build}/${_exe}")
  endif()
endforeach()

message(STATUS "installed ${_prefix}; example plugins in ${_prefix}/lib/nerfvins/plugins; "
               "example clients ${_client_build}/nerfvins-example-{status,stream}")
