
set(hisc_device_sources
  io/ip_reassembly.cpp
  io/lcm_log_reader.cpp
  io/npy_writer.cpp
  io/npz_reader.cpp
  io/pcap_reader.cpp
  mocap/pns_assembler.cpp
  mocap/pns_datagram.cpp
  mocap/pns_encode.cpp
  mocap/pns_frame.cpp
  mocap/pns_text.cpp
  ouster/crc64.cpp
  ouster/data_format.cpp
  ouster/decoder.cpp
  ouster/frame_assembler.cpp
  ouster/imu_packet.cpp
  ouster/json_fields.cpp
  ouster/lidar_packet.cpp
  ouster/metadata.cpp
  ouster/packet_check.cpp
  ouster/packet_format.cpp
  ouster/packet_source.cpp
  ouster/profile.cpp
  ouster/xyz_lut.cpp
)
list(TRANSFORM hisc_device_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
# The fuzz targets build the same sources again, instrumented.
set(HISC_DEVICE_SOURCES ${hisc_device_sources} PARENT_SCOPE)

add_library(hisc_device STATIC ${hisc_device_sources})
# Points must equal ouster-sdk's bit for bit: no fused multiply-add.
set_source_files_properties(ouster/xyz_lut.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_include_directories(hisc_device PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set(HISC_DEVICE_DEPS
  hisc_lcmtypes Eigen3::Eigen nlohmann_json::nlohmann_json PkgConfig::PCAP PkgConfig::LZMA ZLIB::ZLIB)
set(HISC_DEVICE_DEPS ${HISC_DEVICE_DEPS} PARENT_SCOPE)
target_link_libraries(hisc_device PUBLIC ${HISC_DEVICE_DEPS})
add_subdirectory(replay)
add_subdirectory(capture)
add_subdirectory(sync)
add_subdirectory(odometry)
