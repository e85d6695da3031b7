cmake_minimum_required(VERSION 3.25)
project(NerfVins VERSION 0.1.0 LANGUAGES C CXX)

# ---------------------------------------------------------------------------
# Build configuration
#   Release is the default. Extra build types:
#     Asan  - AddressSanitizer + UndefinedBehaviorSanitizer, -O1 -g
#     Tsan  - ThreadSanitizer, -O1 -g
# ---------------------------------------------------------------------------
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set_property(CACHE CMAKE_BUILD_TYPE PROPERTY STRINGS Release Debug RelWithDebInfo Asan Tsan)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(NERFVINS_BUILD_TESTS "Build unit, integration and e2e tests" ON)
option(NERFVINS_BUILD_BENCH "Build benchmarks" ON)
option(NERFVINS_NATIVE "Compile with -march=native (not for portable packages)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_C_FLAGS_RELEASE "-O3 -DNDEBUG")
set(_san_asan "-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined")
set(_san_tsan "-O1 -g -fno-omit-frame-pointer -fsanitize=thread")
set(CMAKE_CXX_FLAGS_ASAN "${_san_asan}")
set(CMAKE_C_FLAGS_ASAN "${_san_asan}")
set(CMAKE_EXE_LINKER_FLAGS_ASAN "-fsanitize=address,undefined")
set(CMAKE_SHARED_LINKER_FLAGS_ASAN "-fsanitize=address,undefined")
set(CMAKE_CXX_FLAGS_TSAN "${_san_tsan}")
set(CMAKE_C_FLAGS_TSAN "${_san_tsan}")
set(CMAKE_EXE_LINKER_FLAGS_TSAN "-fsanitize=thread")
set(CMAKE_SHARED_LINKER_FLAGS_TSAN "-fsanitize=thread")

# x86-64-v2 (SSE4.2/POPCNT) is safe on every machine we target; AVX2 is opt-in.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  if(NERFVINS_NATIVE)
    add_compile_options(-march=native)
  else()
    add_compile_options(-msse4.2 -mpopcnt)
  endif()
endif()

add_compile_options(-Wall -Wextra)

# Output layout: build/bin for executables, build/lib for libraries and
# build/lib/nerfvins/plugins for plugin .so files (the same relative layout as
# an installed prefix, so executables find plugins through $ORIGIN/../lib/...).
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(NERFVINS_PLUGIN_OUTPUT_DIR ${CMAKE_BINARY_DIR}/lib/nerfvins/plugins)
include(GNUInstallDirs)
set(NERFVINS_PLUGIN_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/nerfvins/plugins)

# ---------------------------------------------------------------------------
# Dependencies: Debian 12 packages only (see README / tools/scripts/setup_deps.sh)
# ---------------------------------------------------------------------------
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d video dnn dnn_superres)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

include(cmake/NerfVinsHelpers.cmake)
include(cmake/NerfVinsInstall.cmake)  # install rules + the CMake package (find_package(NerfVins))

if(NERFVINS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(NERFVINS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

# Layering (bottom-up): util -> geometry -> sensor -> estimator -> plugin_host -> service.
# Plugins depend only on the SDK (+ util/geometry, header-compatible, Eigen only).
add_subdirectory(plugins/sdk)
add_subdirectory(server)
add_subdirectory(plugins)
add_subdirectory(proto)
add_subdirectory(client)
add_subdirectory(tools)
if(NERFVINS_BUILD_TESTS OR NERFVINS_BUILD_BENCH)
  add_subdirectory(tests)
endif()

# `nerfvins_apps`: what `cmake --install` ships (the nerfvins-* tools and the
# production plugins), without the tests: the demo builds only this.
get_property(_nerfvins_shipped GLOBAL PROPERTY NERFVINS_SHIPPED_TARGETS)
add_custom_target(nerfvins_apps)
add_dependencies(nerfvins_apps ${_nerfvins_shipped})
