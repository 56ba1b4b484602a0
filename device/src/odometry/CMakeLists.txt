add_library(hisc_odometry STATIC
  downsample.cpp
  imu_filter.cpp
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

add_executable(odometry_tests
  tests/synthetic_world.cpp
  tests/test_odometry.cpp
  tests/test_voxel_map.cpp
)
target_link_libraries(odometry_tests PRIVATE hisc_odometry hisc_sync GTest::gtest_main)
target_compile_definitions(odometry_tests PRIVATE HISC_SOURCE_DIR="${CMAKE_SOURCE_DIR}/..")
include(GoogleTest)
gtest_discover_tests(odometry_tests DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 900)
