# storage: the server's escrow (SQLite or PostgreSQL rows + blob files), key vault, tokens, claims, audit chain.
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
add_library(pointmark_storage STATIC
  asset_store.cc
  audit_log.cc
  blob_store.cc
  claim_store.cc
  clock.cc
  crypto.cc
  database.cc
  escrow.cc
  escrow_copy.cc
  evidence_keys.cc
  file_lock.cc
  file_system.cc
  key_vault.cc
  master_key.cc
  pagination.cc
  postgres.cc
  schema.cc
  sqlite.cc
  token_store.cc)
target_include_directories(pointmark_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_storage
  PUBLIC pointmark_base
  PRIVATE pointmark_evidence SQLite::SQLite3 PkgConfig::LIBPQ OpenSSL::Crypto Threads::Threads)

# Test-only: fault injection (a SQLite VFS) and a real PostgreSQL server the
# tests start; linked by the tests, never by the server.
add_library(pointmark_storage_testing STATIC testing/fault_injecting_vfs.cc
  testing/postgres_server.cc)
target_link_libraries(pointmark_storage_testing
  PUBLIC pointmark_storage
  PRIVATE SQLite::SQLite3 Threads::Threads)
