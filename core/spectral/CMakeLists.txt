# spectral: the smallest eigenpairs of a patch Laplacian (shift-invert Lanczos
# over a sparse LDL^T), with the dense kernels in BLAS/LAPACK.
# OpenBLAS (Debian package libopenblas-dev) picks AVX2/AVX-512 code at run time.
# It is opened at the first call (blas_lapack.h says why), not linked; the
# configure step still requires it, as the build's users need it at run time.
set(BLA_VENDOR OpenBLAS)
find_package(LAPACK REQUIRED)
add_library(pointmark_spectral STATIC
  blas_lapack.cc
  eigen_solver.cc
  ldlt_solver.cc
  shift_invert_lanczos.cc
  spectrum_slicing.cc
  tridiagonal_eigen.cc)
target_include_directories(pointmark_spectral PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_spectral PUBLIC pointmark_geometry PRIVATE ${CMAKE_DL_LIBS})
