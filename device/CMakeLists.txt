cmake_minimum_required(VERSION 3.22)
project(hisc4d_device LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_compile_options(-Wall -Wextra)

set(HISC_COMMON_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../common)

find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
pkg_check_modules(PCAP REQUIRED IMPORTED_TARGET libpcap)
pkg_check_modules(LZMA REQUIRED IMPORTED_TARGET liblzma)
find_package(ZLIB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_program(LCM_GEN lcm-gen REQUIRED)

include(cmake/lcmtypes.cmake)
hisc_generate_lcmtypes(hisc_lcmtypes ${HISC_COMMON_DIR}/lcmtypes)

# Before the subdirectories: modules register their own gtest executables (src/capture, src/replay, ...).
enable_testing()
add_subdirectory(src)
add_subdirectory(tools)

add_subdirectory(tests)

# libFuzzer needs clang; with another compiler the fuzz targets are simply not built.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_subdirectory(fuzz)
endif()
