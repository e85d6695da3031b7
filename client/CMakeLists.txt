# The client library (NerfVins::client, public header client/include/nerfvins/client.h)
# and nerfvins-client (subcommands in client/cli/<name>_command.cc).
nerfvins_add_library(client
  SOURCES client.cc
  # NerfVins::proto is public for client_proto.h (client.h itself has no proto types).
  PUBLIC_DEPS NerfVins::sensor NerfVins::sdk NerfVins::proto
  PRIVATE_DEPS NerfVins::service_convert gRPC::grpc++ opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(nerfvins_client PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# What the subcommands share (RunStream, ...), so tests can call them in-process.
nerfvins_add_library(client_cli
  SOURCES cli/stream.cc cli/stream_command.cc
  PUBLIC_DEPS NerfVins::client NerfVins::sensor CLI11::CLI11
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)

nerfvins_add_executable(nerfvins-client SOURCES cli/main.cc DEPS NerfVins::client_cli CLI11::CLI11)

nerfvins_add_test(client_session_open_test SOURCES client_test.cc
  DEPS NerfVins::client NerfVins::service NerfVins::service_testing LABELS integration TIMEOUT 120)
add_subdirectory(loadtest)  # the loadtest subcommand
