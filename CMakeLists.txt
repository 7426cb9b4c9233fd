cmake_minimum_required(VERSION 3.25)
project(pointmark VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(POINTMARK_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(POINTMARK_BUILD_TESTS "Build the GoogleTest suites" ON)
option(POINTMARK_BUILD_BENCH "Build the benchmarks" ON)
option(POINTMARK_BUILD_SERVICE "Build storage, server and client (needs gRPC)" ON)
option(POINTMARK_FUZZ "Build the libFuzzer targets of fuzz/ (clang; ASan + UBSan)" OFF)

add_compile_options(-Wall -Wextra)
if(POINTMARK_SANITIZE)
  # -O1 keeps sanitized test runs within minutes; asserts stay on (Debug).
  add_compile_options(-O1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Line tables are enough for sanitizer reports and cut the build by a third.
  set(CMAKE_CXX_FLAGS_DEBUG "-g1")
endif()
if(POINTMARK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "POINTMARK_FUZZ needs clang (CXX=clang++ CC=clang)")
  endif()
  # Coverage for libFuzzer in every library; the fuzzer binaries add its main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
# Release-grade optimisation even in RelWithDebInfo: the eigen step dominates.
# Line tables (-g1) are what profiles need; full debug info made a heavy test
# file (tests/core/attacks_test.cc) compile 1.4x slower (for gdb: Debug).
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenSSL REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)

enable_testing()

add_subdirectory(base)
add_subdirectory(core)
add_subdirectory(evidence)
add_subdirectory(report)
if(POINTMARK_BUILD_SERVICE)
  add_subdirectory(proto)
  add_subdirectory(storage)
  add_subdirectory(server)
  add_subdirectory(client)
endif()
add_subdirectory(lab)
if(POINTMARK_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(POINTMARK_BUILD_TESTS OR POINTMARK_FUZZ)
  add_subdirectory(fuzz)
endif()
if(POINTMARK_BUILD_BENCH)
  add_subdirectory(bench)
endif()
