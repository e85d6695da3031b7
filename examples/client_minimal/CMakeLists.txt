# A minimal out-of-tree client of nerfvins-server, built against an installed
# NerfVins with the generated gRPC API (component `proto`, docs/PLUGINS.md):
#
#   cmake -S examples/client_minimal -B build-client -DCMAKE_PREFIX_PATH=$HOME/nerfvins
#   cmake --build build-client
#   build-client/nerfvins-example-status 127.0.0.1:50051
#
# Needs Protobuf and gRPC (Debian 12: libprotobuf-dev libgrpc++-dev), which
# find_package(NerfVins COMPONENTS proto) looks up itself.
cmake_minimum_required(VERSION 3.16)
project(nerfvins_client_minimal VERSION 1.0.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# NerfVins::proto: nerfvins/v1/localization.{pb,grpc.pb}.h + the compiled messages and stubs.
find_package(NerfVins 0.1 REQUIRED COMPONENTS proto)

add_executable(nerfvins-example-status status.cc)
target_link_libraries(nerfvins-example-status PRIVATE NerfVins::proto)
target_compile_options(nerfvins-example-status PRIVATE -Wall -Wextra)
install(TARGETS nerfvins-example-status RUNTIME DESTINATION bin)
