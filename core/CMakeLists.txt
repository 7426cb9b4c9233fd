# core: the watermarking method. Depends on no other target of ours and on no gRPC.
file(GLOB POINTMARK_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(pointmark_core STATIC ${POINTMARK_CORE_SOURCES})
# LZF for PCD binary_compressed (Debian package liblzf-dev).
find_package(liblzf REQUIRED)
# BLAS and LAPACK for the eigen solver's dense kernels (core/blas_lapack.h):
# OpenBLAS (Debian package libopenblas-dev) picks AVX2/AVX-512 code at run time.
set(BLA_VENDOR OpenBLAS)
find_package(LAPACK REQUIRED)
target_include_directories(pointmark_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_core
  PUBLIC Eigen3::Eigen
  PRIVATE OpenSSL::Crypto ZLIB::ZLIB Threads::Threads liblzf::liblzf LAPACK::LAPACK)
