pkg_check_modules(LZMA REQUIRED IMPORTED_TARGET liblzma)

add_library(hisc_device STATIC
  io/ip_reassembly.cpp
  io/pcap_reader.cpp
  io/npy_writer.cpp
  ouster/crc64.cpp
)
target_include_directories(hisc_device PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hisc_device PUBLIC
  hisc_lcmtypes Eigen3::Eigen nlohmann_json::nlohmann_json PkgConfig::PCAP PkgConfig::LZMA)
