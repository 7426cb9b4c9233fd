# pointmark_proto: generated Protobuf and gRPC C++ code for pointmark.v1.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

# Paths below proto/, without ".proto". grpc/health/v1/health is here for the
# client's stub only; the server serves it with gRPC's default health service.
set(POINTMARK_PROTOS
  pointmark/v1/common pointmark/v1/watermark pointmark/v1/admin
  grpc/health/v1/health)
set(POINTMARK_PROTO_SRCS)
set(POINTMARK_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR})
foreach(name ${POINTMARK_PROTOS})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/${name}.proto)
  set(out ${POINTMARK_PROTO_OUT}/${name})
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${POINTMARK_PROTO_OUT}
      --grpc_out=${POINTMARK_PROTO_OUT}
      --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
      ${src}
    DEPENDS ${src}
    COMMENT "protoc ${name}.proto")
  list(APPEND POINTMARK_PROTO_SRCS ${out}.pb.cc ${out}.grpc.pb.cc)
endforeach()

add_library(pointmark_proto STATIC ${POINTMARK_PROTO_SRCS})
target_include_directories(pointmark_proto PUBLIC ${POINTMARK_PROTO_OUT})
target_link_libraries(pointmark_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to fix.
target_compile_options(pointmark_proto PRIVATE -Wno-unused-parameter)
