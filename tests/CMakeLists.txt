find_package(GTest REQUIRED)
include(GoogleTest)

# One GoogleTest binary per layer; each test file is one concept.
file(GLOB POINTMARK_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*_test.cc)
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
  file(GLOB POINTMARK_STORAGE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/storage/*_test.cc)
  if(POINTMARK_STORAGE_TESTS)
    add_executable(storage_tests ${POINTMARK_STORAGE_TESTS})
    target_link_libraries(storage_tests PRIVATE pointmark_storage GTest::gtest_main)
    gtest_discover_tests(storage_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS storage)
  endif()
  file(GLOB POINTMARK_CLIENT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/client/*_test.cc)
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
