# nerfvins/v1/*.proto -> NerfVins::proto (messages + gRPC stubs).
# Generated sources land in build/generated/nerfvins/v1/.
find_program(NERFVINS_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
set(_proto_src_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_gen_dir ${PROJECT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${_gen_dir})

set(_protos nerfvins/v1/localization.proto)
set(_gen_srcs)
foreach(_p ${_protos})
  get_filename_component(_dir ${_p} DIRECTORY)
  get_filename_component(_name ${_p} NAME_WE)
  set(_base ${_gen_dir}/${_dir}/${_name})
  add_custom_command(
    OUTPUT ${_base}.pb.cc ${_base}.pb.h ${_base}.grpc.pb.cc ${_base}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${_proto_src_dir}
      --cpp_out=${_gen_dir}
      --grpc_out=${_gen_dir}
      --plugin=protoc-gen-grpc=${NERFVINS_GRPC_CPP_PLUGIN}
      ${_proto_src_dir}/${_p}
    DEPENDS ${_proto_src_dir}/${_p}
    COMMENT "protoc ${_p}")
  list(APPEND _gen_srcs ${_base}.pb.cc ${_base}.grpc.pb.cc)
endforeach()

add_library(nerfvins_proto STATIC ${_gen_srcs})
add_library(NerfVins::proto ALIAS nerfvins_proto)
target_include_directories(nerfvins_proto PUBLIC
  $<BUILD_INTERFACE:${_gen_dir}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/nerfvins/generated>)
target_link_libraries(nerfvins_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to warn about.
target_compile_options(nerfvins_proto PRIVATE -w)
install(DIRECTORY ${_proto_src_dir}/nerfvins DESTINATION ${CMAKE_INSTALL_DATADIR}/nerfvins/proto)
