# Minimal out-of-tree clients of nerfvins-server, built against an installed
# NerfVins with the client library (component `client`, docs/PLUGINS.md section 8):
#
#   cmake -S examples/client_minimal -B build-client -DCMAKE_PREFIX_PATH=$HOME/nerfvins
#   cmake --build build-client
#   build-client/nerfvins-example-status 127.0.0.1:50051   # status, plugins, maps
#   build-client/nerfvins-example-stream 127.0.0.1:50051   # a 2 s session, one pose per frame
#
# find_package(NerfVins COMPONENTS client) looks up what the library links
# itself: Protobuf, gRPC and OpenCV (Debian 12: libprotobuf-dev libgrpc++-dev
# libopencv-dev).
cmake_minimum_required(VERSION 3.16)
project(nerfvins_client_minimal VERSION 1.0.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# NerfVins::client: nerfvins/client.h (Client, Session) + the SDK types it uses.
find_package(NerfVins 0.1 REQUIRED COMPONENTS client)

foreach(_example status stream)
  add_executable(nerfvins-example-${_example} ${_example}.cc)
  target_link_libraries(nerfvins-example-${_example} PRIVATE NerfVins::client)
  target_compile_options(nerfvins-example-${_example} PRIVATE -Wall -Wextra)
  install(TARGETS nerfvins-example-${_example} RUNTIME DESTINATION bin)
endforeach()
