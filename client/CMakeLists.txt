# The client library (NerfVins::client) and nerfvins-client (subcommands in
# client/cli/<name>_command.cc, the load test in client/loadtest/).
#
# The library's public headers, client/include/nerfvins/{client.h,client_proto.h}, include
# only the SDK (nerfvins/sdk/*.h), the generated API (client_proto.h) and each other, so they
# work from an installed prefix: `cmake --install` puts them in <prefix>/include/nerfvins/ and
# the library in <prefix>/lib (cmake/NerfVinsInstall.cmake), and
# find_package(NerfVins COMPONENTS client) gives NerfVins::client (examples/client_minimal).
nerfvins_add_library(client
  SOURCES client.cc
  # NerfVins::proto is public for client_proto.h (client.h itself has no proto types).
  PUBLIC_DEPS NerfVins::sdk NerfVins::proto
  # The proto <-> library conversions shared with the server; link-only once installed.
  PRIVATE_DEPS NerfVins::service_convert gRPC::grpc++ opencv_core opencv_imgproc opencv_imgcodecs)
# In the tree: the repository root (as every module) and include/. Installed: <prefix>/include
# only (#include "nerfvins/client.h"), not the helper's <prefix>/include/nerfvins.
set_property(TARGET nerfvins_client PROPERTY INTERFACE_INCLUDE_DIRECTORIES
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(nerfvins_client PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
install(DIRECTORY include/nerfvins DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# What the subcommands share (RunStream, ...), so tests can call them in-process.
nerfvins_add_library(client_cli
  SOURCES cli/stream.cc cli/stream_command.cc
  PUBLIC_DEPS NerfVins::client NerfVins::sensor CLI11::CLI11
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)

nerfvins_add_executable(nerfvins-client SOURCES cli/main.cc DEPS NerfVins::client_cli CLI11::CLI11)

nerfvins_add_test(client_stream_test SOURCES cli/stream_test.cc DEPS NerfVins::client_cli)
nerfvins_add_test(client_session_open_test SOURCES client_test.cc
  DEPS NerfVins::client NerfVins::service NerfVins::service_testing LABELS integration TIMEOUT 120)
add_subdirectory(loadtest)  # the loadtest subcommand
