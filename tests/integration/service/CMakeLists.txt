# Integration tests of the localization server (issue 6): a real gRPC server
# on loopback (free ports), the client library, and the real binaries.

# Helpers without server code (subprocesses, openssl).
add_library(nerfvins_service_process_util STATIC process_util.cc)
target_link_libraries(nerfvins_service_process_util PUBLIC NerfVins::testkit)
target_include_directories(nerfvins_service_process_util PUBLIC ${PROJECT_SOURCE_DIR})

# In-process server helpers.
add_library(nerfvins_service_test_util STATIC service_test_util.cc)
target_link_libraries(nerfvins_service_test_util
  PUBLIC NerfVins::service NerfVins::service_testing nerfvins_service_process_util gRPC::grpc++ GTest::gtest)

nerfvins_add_test(service_status_codes_test SOURCES status_codes_test.cc
  DEPS nerfvins_service_test_util LABELS integration TIMEOUT 120)
# Map sessions load the test plugins (renderer "stub", descriptor "testgrid").
if(TARGET service_status_codes_test AND TARGET nerfvins_testing_plugins)
  add_dependencies(service_status_codes_test nerfvins_testing_plugins)
endif()
nerfvins_add_test(service_auth_tls_test SOURCES auth_tls_test.cc
  DEPS nerfvins_service_test_util NerfVins::client LABELS integration TIMEOUT 120)
nerfvins_add_test(service_lifecycle_test SOURCES lifecycle_test.cc
  DEPS nerfvins_service_test_util LABELS integration TIMEOUT 120)

# The real binary as a subprocess + health / reflection clients from our own
# protocol declarations (protos/). Links no server code.
set(_st_proto_dir ${CMAKE_CURRENT_SOURCE_DIR}/protos)
set(_st_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${_st_gen_dir})
set(_st_srcs)
foreach(_name nv_test_health nv_test_reflection)
  add_custom_command(
    OUTPUT ${_st_gen_dir}/${_name}.pb.cc ${_st_gen_dir}/${_name}.pb.h
           ${_st_gen_dir}/${_name}.grpc.pb.cc ${_st_gen_dir}/${_name}.grpc.pb.h
    COMMAND protobuf::protoc --proto_path=${_st_proto_dir} --cpp_out=${_st_gen_dir} --grpc_out=${_st_gen_dir}
      --plugin=protoc-gen-grpc=${NERFVINS_GRPC_CPP_PLUGIN} ${_st_proto_dir}/${_name}.proto
    DEPENDS ${_st_proto_dir}/${_name}.proto
    COMMENT "protoc ${_name}.proto (test clients)")
  list(APPEND _st_srcs ${_st_gen_dir}/${_name}.pb.cc ${_st_gen_dir}/${_name}.grpc.pb.cc)
endforeach()
add_library(nerfvins_service_test_protos STATIC ${_st_srcs})
target_include_directories(nerfvins_service_test_protos PUBLIC ${_st_gen_dir})
target_link_libraries(nerfvins_service_test_protos PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(nerfvins_service_test_protos PRIVATE -w)

nerfvins_add_test(service_server_process_test SOURCES server_process_test.cc
  DEPS nerfvins_service_test_protos nerfvins_service_process_util NerfVins::proto LABELS integration TIMEOUT 120)
if(TARGET service_server_process_test)
  add_dependencies(service_server_process_test nerfvins-server)
endif()
