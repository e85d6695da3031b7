# The gRPC localization server (issue 6): NerfVins::service + nerfvins-server.
#   NerfVins::service_convert  proto <-> library types (shared with the client)
#   NerfVins::service          sessions, queues, auth, the gRPC service, the server
#   nerfvins-server            thin main

nerfvins_add_library(service_convert
  SOURCES conversions.cc
  PUBLIC_DEPS NerfVins::proto NerfVins::sensor NerfVins::sdk)

find_package(OpenSSL REQUIRED)  # tls.cert_file / key_file checks (--check-config)

nerfvins_add_library(service
  SOURCES server_options.cc text.cc override_policy.cc frame_decoder.cc map_catalog.cc
    session_pipeline.cc session_factory.cc session.cc session_manager.cc auth.cc
    localization_service.cc server.cc
  PUBLIC_DEPS NerfVins::service_convert NerfVins::session NerfVins::localizer NerfVins::estimator NerfVins::plugin_host NerfVins::sensor
    NerfVins::sdk NerfVins::proto gRPC::grpc++ spdlog::spdlog opencv_core yaml-cpp
  PRIVATE_DEPS gRPC::grpc++_reflection opencv_imgcodecs opencv_imgproc OpenSSL::Crypto)
target_compile_definitions(nerfvins_service PRIVATE NERFVINS_VERSION="${PROJECT_VERSION}")

# Test support: a deterministic synthetic stream (tests, fuzzer).
nerfvins_add_library(service_testing
  SOURCES testing/synthetic_stream.cc
  PUBLIC_DEPS NerfVins::service_convert NerfVins::sensor opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs)

nerfvins_add_executable(nerfvins-server SOURCES main.cc DEPS NerfVins::service CLI11::CLI11)

# Unit tests (no network).
nerfvins_add_test(service_server_options_test SOURCES server_options_test.cc DEPS NerfVins::service)
nerfvins_add_test(service_conversions_test SOURCES conversions_test.cc DEPS NerfVins::service_convert)
nerfvins_add_test(service_frame_decoder_test SOURCES frame_decoder_test.cc
  DEPS NerfVins::service opencv_imgcodecs)
nerfvins_add_test(service_auth_test SOURCES auth_test.cc DEPS NerfVins::service)
nerfvins_add_test(service_map_catalog_test SOURCES map_catalog_test.cc DEPS NerfVins::service)
nerfvins_add_test(service_session_test SOURCES session_test.cc DEPS NerfVins::service NerfVins::service_testing)
nerfvins_add_test(service_override_policy_test SOURCES override_policy_test.cc DEPS NerfVins::service)
nerfvins_add_test(service_text_test SOURCES text_test.cc DEPS NerfVins::service)

# libFuzzer target over the session state machine (ClientMessage sequences,
# no network). Only with clang: -DNERFVINS_BUILD_FUZZERS=ON, see
# tools/scripts/fuzz_service.sh.
option(NERFVINS_BUILD_FUZZERS "Build libFuzzer targets (clang only)" OFF)
if(NERFVINS_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "NERFVINS_BUILD_FUZZERS needs clang (got ${CMAKE_CXX_COMPILER_ID})")
  endif()
  add_executable(fuzz_service_session fuzz_session.cc)
  target_link_libraries(fuzz_service_session PRIVATE NerfVins::service NerfVins::service_testing)
  target_compile_options(fuzz_service_session PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_service_session PRIVATE -fsanitize=fuzzer,address,undefined)
endif()
