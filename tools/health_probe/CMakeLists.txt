# nerfvins-health-probe: grpc.health.v1 Check against an address; exit 0 when
# SERVING (the Docker HEALTHCHECK of docker/Dockerfile).
#   nerfvins_health_probe   library: RunHealthProbe(options)
#   nerfvins-health-probe   thin CLI

# The grpc.health.v1 client stubs, generated from our own declaration of the
# protocol (libgrpc++ implements the server side without exporting protobuf
# types, so there is no descriptor clash).
set(_hp_proto_dir ${CMAKE_CURRENT_SOURCE_DIR}/proto)
set(_hp_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(_hp_base ${_hp_gen_dir}/grpc/health/v1/health)
file(MAKE_DIRECTORY ${_hp_gen_dir})
add_custom_command(
  OUTPUT ${_hp_base}.pb.cc ${_hp_base}.pb.h ${_hp_base}.grpc.pb.cc ${_hp_base}.grpc.pb.h
  COMMAND protobuf::protoc
    --proto_path=${_hp_proto_dir}
    --cpp_out=${_hp_gen_dir}
    --grpc_out=${_hp_gen_dir}
    --plugin=protoc-gen-grpc=${NERFVINS_GRPC_CPP_PLUGIN}
    ${_hp_proto_dir}/grpc/health/v1/health.proto
  DEPENDS ${_hp_proto_dir}/grpc/health/v1/health.proto
  COMMENT "protoc grpc/health/v1/health.proto")
add_library(nerfvins_health_proto STATIC ${_hp_base}.pb.cc ${_hp_base}.grpc.pb.cc)
target_include_directories(nerfvins_health_proto PUBLIC $<BUILD_INTERFACE:${_hp_gen_dir}>)
target_link_libraries(nerfvins_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(nerfvins_health_proto PRIVATE -w)

nerfvins_add_library(health_probe
  SOURCES health_probe.cc
  PUBLIC_DEPS NerfVins::sdk
  PRIVATE_DEPS nerfvins_health_proto gRPC::grpc++)

nerfvins_add_executable(nerfvins-health-probe SOURCES main.cc
  DEPS NerfVins::health_probe CLI11::CLI11)

# In-process gRPC servers with the default health service; no network beyond loopback.
nerfvins_add_test(health_probe_test SOURCES health_probe_test.cc
  DEPS NerfVins::health_probe gRPC::grpc++ LABELS unit)
if(TARGET health_probe_test)
  add_dependencies(health_probe_test nerfvins-health-probe)
  target_compile_definitions(health_probe_test PRIVATE
    NERFVINS_HEALTH_PROBE_EXE="$<TARGET_FILE:nerfvins-health-probe>")
endif()
