# C++ headers generated from the shared LCM schema at build time (never committed).
function(hisc_generate_lcmtypes target schema_dir)
  file(GLOB lcm_files CONFIGURE_DEPENDS ${schema_dir}/*.lcm)
  set(out_dir ${CMAKE_BINARY_DIR}/lcmtypes/cpp)
  set(headers)
  foreach(lcm_file ${lcm_files})
    get_filename_component(name ${lcm_file} NAME_WE)
    list(APPEND headers ${out_dir}/hiscmsg/${name}.hpp)
  endforeach()
  add_custom_command(
    OUTPUT ${headers}
    COMMAND ${LCM_GEN} --cpp --cpp-hpath ${out_dir} ${lcm_files}
    DEPENDS ${lcm_files}
    COMMENT "Generating C++ LCM types from ${schema_dir}")
  add_custom_target(${target}_gen DEPENDS ${headers})
  add_library(${target} INTERFACE)
  add_dependencies(${target} ${target}_gen)
  target_include_directories(${target} INTERFACE ${out_dir})
  target_link_libraries(${target} INTERFACE PkgConfig::LCM)
endfunction()
