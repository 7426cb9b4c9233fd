find_package(GTest REQUIRED)
include(GoogleTest)

# One GoogleTest binary per layer; each test file is one concept. Sources are
# listed, not globbed, so a new file is added on purpose.
#   pointmark_test_binary(NAME LABEL SOURCES ... LIBS ...)
function(pointmark_test_binary name label)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE POINTMARK_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${label})
endfunction()

pointmark_test_binary(core_tests core LIBS pointmark_core SOURCES
  core/attacks_test.cc
  core/blas_concurrency_test.cc
  core/cloud_io_files_test.cc
  core/cloud_io_lzf_test.cc
  core/cloud_io_malformed_test.cc
  core/cloud_io_pcd_test.cc
  core/cloud_io_ply_test.cc
  core/cloud_io_xyz_test.cc
  core/copy_test.cc
  core/detection_test.cc
  core/eigen_solver_test.cc
  core/global_registration_test.cc
  core/identify_test.cc
  core/kd_tree_test.cc
  core/knn_graph_test.cc
  core/ldlt_solver_test.cc
  core/mls_test.cc
  core/parallel_test.cc
  core/cpu_count_test.cc
  core/patching_test.cc
  core/record_io_test.cc
  core/registration_test.cc
  core/scene_attacks_test.cc
  core/spectrum_slicing_test.cc
  core/status_test.cc
  core/tridiagonal_eigen_test.cc
  core/watermark_bits_test.cc
  core/watermark_test.cc)

pointmark_test_binary(lab_tests lab LIBS pointmark_lab_lib SOURCES
  lab/lab_cli_test.cc
  lab/local_report_test.cc
  lab/wild_bench_test.cc)
target_compile_definitions(lab_tests PRIVATE POINTMARK_LAB_BIN="$<TARGET_FILE:pointmark-lab>")
add_dependencies(lab_tests pointmark-lab)

# Claim reports: the page, its pictures' data, and a real browser (chromium).
find_package(PNG REQUIRED)
pointmark_test_binary(evidence_tests evidence LIBS pointmark_evidence PNG::PNG SOURCES
  evidence/report_browser_test.cc
  evidence/report_html_test.cc
  evidence/signature_test.cc
  evidence/test_payloads.cc
  evidence/views_test.cc)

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
  pointmark_test_binary(storage_tests storage LIBS pointmark_storage pointmark_storage_testing
                        pointmark_evidence SOURCES
    storage/asset_store_test.cc
    storage/audit_log_test.cc
    storage/blob_store_test.cc
    storage/claim_store_test.cc
    storage/crypto_test.cc
    storage/escrow_test.cc
    storage/evidence_keys_test.cc
    storage/key_vault_test.cc
    storage/master_key_test.cc
    storage/postgres_test.cc
    storage/sqlite_faults_test.cc
    storage/sqlite_test.cc
    storage/token_store_test.cc)
  pointmark_test_binary(client_tests client LIBS pointmark_client_lib SOURCES
    client/client_config_test.cc
    client/file_transfer_test.cc
    client/proto_json_test.cc)
  pointmark_test_binary(server_tests server LIBS pointmark_server_lib pointmark_storage_testing SOURCES
    server/admin_services_test.cc
    server/basis_cache_test.cc
    server/call_drain_test.cc
    server/claim_report_test.cc
    server/config_test.cc
    server/connection_test.cc
    server/embed_faults_test.cc
    server/embed_service_test.cc
    server/gc_integration_test.cc
    server/identify_service_test.cc
    server/integration_test.cc
    server/json_schema_test.cc
    server/maintenance_test.cc
    server/memory_budget_test.cc
    server/progress_throttle_test.cc
    server/proto_convert_test.cc
    server/reflection_test.cc
    server/refusal_audit_test.cc
    server/replicas_test.cc
    server/revocation_test.cc
    server/roles_test.cc
    server/server_app_test.cc
    server/status_convert_test.cc
    server/trace_service_test.cc
    server/upload_test.cc
    server/verify_service_test.cc
    server/work_limiter_test.cc)
  # The server tests spawn the real server and client binaries.
  target_compile_definitions(server_tests PRIVATE
    POINTMARK_SERVER_BIN="$<TARGET_FILE:pointmark-server>"
    POINTMARK_CLIENT_BIN="$<TARGET_FILE:pointmark>")
  add_dependencies(server_tests pointmark-server pointmark)
  # The heaviest headers of the server tests (gRPC's), parsed once per binary.
  # Only here: precompiled, libstdc++ loses its system-header status, and
  # GCC 12's false -Warray-bounds in std::string shows up in some core tests.
  target_precompile_headers(server_tests PRIVATE <gtest/gtest.h> <grpcpp/grpcpp.h>
                            <nlohmann/json.hpp>)

  # The crash loop (docs/reliability.md): kill -9 the real server at random
  # moments and check the escrow after each restart. A plain program with a
  # summary; gtest only for server_process.h's checks. CI runs 20 kills in the
  # release-grade build; the sanitizer run builds a fixed target list
  # (scripts/test.sh) without crash_loop, so the test is not registered there.
  find_package(SQLite3 REQUIRED)
  add_executable(crash_loop server/crash_loop.cc)
  target_link_libraries(crash_loop PRIVATE pointmark_server_lib pointmark_storage_testing
    SQLite::SQLite3 GTest::gtest)
  target_compile_definitions(crash_loop PRIVATE
    POINTMARK_SERVER_BIN="$<TARGET_FILE:pointmark-server>"
    POINTMARK_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
  add_dependencies(crash_loop pointmark-server)
  if(NOT POINTMARK_SANITIZE)
    add_test(NAME CrashLoop.TwentyKills COMMAND crash_loop --kills 20 --seed 14)
    set_tests_properties(CrashLoop.TwentyKills PROPERTIES LABELS server TIMEOUT 600)
    # The same checks with the rows in a PostgreSQL the campaign starts (issue 17).
    add_test(NAME CrashLoop.TwentyKillsOnPostgres
             COMMAND crash_loop --kills 20 --seed 17 --backend postgresql)
    set_tests_properties(CrashLoop.TwentyKillsOnPostgres PROPERTIES LABELS server TIMEOUT 600)
  endif()

  # Deployment files (docs/deploy.md): the systemd unit's first start, and the
  # Kubernetes manifests checked offline (kubectl kustomize + the API schema;
  # skipped, and said so, where kubectl is missing).
  add_test(NAME Deploy.SystemdFirstStartKeepsTheTokenOutOfTheJournal
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/systemd_unit_test.sh
                   $<TARGET_FILE:pointmark-server> ${PROJECT_SOURCE_DIR})
  # The entrypoint's first start of replicas on PostgreSQL (a server the test starts).
  add_test(NAME Deploy.EntrypointReplicasOnPostgresInitOnce
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/entrypoint_replicas_test.sh
                   $<TARGET_FILE_DIR:pointmark-server> $<TARGET_FILE_DIR:pointmark>
                   ${PROJECT_SOURCE_DIR})
  add_test(NAME Deploy.KubernetesManifestsAreValidAndSafeByDefault
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/deploy/validate-manifests.mjs ${PROJECT_SOURCE_DIR})
  set_tests_properties(Deploy.SystemdFirstStartKeepsTheTokenOutOfTheJournal
                       Deploy.EntrypointReplicasOnPostgresInitOnce
                       Deploy.KubernetesManifestsAreValidAndSafeByDefault
                       PROPERTIES LABELS deploy SKIP_RETURN_CODE 77)
endif()
