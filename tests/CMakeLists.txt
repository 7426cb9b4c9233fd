find_package(GTest REQUIRED)
include(GoogleTest)

# One GoogleTest binary per layer; each test file is one concept. Sources are
# listed, not globbed, so a new file is added on purpose.
set(POINTMARK_CORE_TESTS
  core/attacks_test.cc
  core/blas_concurrency_test.cc
  core/cloud_io_files_test.cc
  core/cloud_io_lzf_test.cc
  core/cloud_io_malformed_test.cc
  core/cloud_io_pcd_test.cc
  core/cloud_io_ply_test.cc
  core/cloud_io_xyz_test.cc
  core/detection_test.cc
  core/eigen_solver_test.cc
  core/kd_tree_test.cc
  core/knn_graph_test.cc
  core/ldlt_solver_test.cc
  core/mls_test.cc
  core/parallel_test.cc
  core/patching_test.cc
  core/record_io_test.cc
  core/registration_test.cc
  core/status_test.cc
  core/tridiagonal_eigen_test.cc
  core/watermark_bits_test.cc
  core/watermark_test.cc)
add_executable(core_tests ${POINTMARK_CORE_TESTS})
target_link_libraries(core_tests PRIVATE pointmark_core GTest::gtest_main)
target_compile_definitions(core_tests PRIVATE POINTMARK_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
gtest_discover_tests(core_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS core)
# The parallel-solve regression once more on Debian's sequential OpenBLAS, which
# update-alternatives may pick instead of the threaded one (libopenblas0-serial).
set(POINTMARK_SEQUENTIAL_OPENBLAS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/openblas-serial)
if(EXISTS ${POINTMARK_SEQUENTIAL_OPENBLAS}/libopenblas.so.0)
  add_test(NAME BlasConcurrencyTest.OnSequentialOpenBlas
           COMMAND core_tests --gtest_filter=BlasConcurrencyTest.*)
  set_tests_properties(BlasConcurrencyTest.OnSequentialOpenBlas PROPERTIES LABELS core
                       ENVIRONMENT LD_LIBRARY_PATH=${POINTMARK_SEQUENTIAL_OPENBLAS})
endif()

if(POINTMARK_BUILD_SERVICE)
  set(POINTMARK_STORAGE_TESTS
  storage/asset_store_test.cc
  storage/audit_log_test.cc
  storage/blob_store_test.cc
  storage/claim_store_test.cc
  storage/crypto_test.cc
  storage/escrow_test.cc
  storage/key_vault_test.cc
  storage/master_key_test.cc
  storage/sqlite_test.cc
  storage/token_store_test.cc)
  if(POINTMARK_STORAGE_TESTS)
    add_executable(storage_tests ${POINTMARK_STORAGE_TESTS})
    target_link_libraries(storage_tests PRIVATE pointmark_storage GTest::gtest_main)
    gtest_discover_tests(storage_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS storage)
  endif()
  set(POINTMARK_CLIENT_TESTS
  client/client_config_test.cc
  client/file_transfer_test.cc
  client/proto_json_test.cc)
  if(POINTMARK_CLIENT_TESTS)
    add_executable(client_tests ${POINTMARK_CLIENT_TESTS})
    target_link_libraries(client_tests PRIVATE pointmark_client_lib GTest::gtest_main)
    gtest_discover_tests(client_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS client)
  endif()
  file(GLOB POINTMARK_SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*_test.cc)
  if(POINTMARK_SERVER_TESTS)
    add_executable(server_tests ${POINTMARK_SERVER_TESTS})
    target_link_libraries(server_tests PRIVATE pointmark_server_lib GTest::gtest_main)
    target_compile_definitions(server_tests PRIVATE
      POINTMARK_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures"
      POINTMARK_SERVER_BIN="$<TARGET_FILE:pointmark-server>"
      POINTMARK_CLIENT_BIN="$<TARGET_FILE:pointmark>")
    add_dependencies(server_tests pointmark-server pointmark)
    gtest_discover_tests(server_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS server)
  endif()
endif()
