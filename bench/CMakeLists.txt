# Benchmark programs: each prints figures (never asserts on time). bench_<name>.c -> bench_<name>.
file(GLOB GM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.c)
foreach(src ${GM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/util.c)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/engine
                             ${CHOLMOD_INCLUDE_DIR})
  target_compile_definitions(${name} PRIVATE GM_SHARED_DATA_DIR="${GM_SHARED_DATA}")
  target_link_libraries(${name} PRIVATE geomask_api geomask_engine)
endforeach()
