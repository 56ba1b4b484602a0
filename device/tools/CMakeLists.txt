add_executable(hisc-ouster-dump hisc_ouster_dump.cpp)
target_link_libraries(hisc-ouster-dump PRIVATE hisc_device CLI11::CLI11)

add_executable(hisc-bench-ouster hisc_bench_ouster.cpp)
target_link_libraries(hisc-bench-ouster PRIVATE hisc_device CLI11::CLI11)

add_executable(hisc-pns-dump hisc_pns_dump.cpp)
target_link_libraries(hisc-pns-dump PRIVATE hisc_device CLI11::CLI11)
