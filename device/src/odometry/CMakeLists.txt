add_library(hisc_odometry STATIC
  downsample.cpp
  imu_track.cpp
  odometry.cpp
  registration.cpp
  scan_builder.cpp
  trajectory_io.cpp
  voxel_map.cpp
)
target_include_directories(hisc_odometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(hisc_odometry PUBLIC hisc_device)

add_executable(hisc-odom hisc_odom.cpp)
target_link_libraries(hisc-odom PRIVATE hisc_odometry CLI11::CLI11)
