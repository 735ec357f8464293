# Benchmark programs: each prints figures (never asserts on time). bench_<name>.c -> bench_<name>.
file(GLOB GM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.c)
foreach(src ${GM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  # tests/support/reference.c: the reference geometry and in-memory field cache the tests use
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/util.c
                 ${CMAKE_SOURCE_DIR}/tests/support/reference.c)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/engine
                             ${CMAKE_SOURCE_DIR}/tests/support
                             ${CHOLMOD_INCLUDE_DIR})
  target_compile_definitions(${name} PRIVATE GM_SHARED_DATA_DIR="${GM_SHARED_DATA}")
  target_link_libraries(${name} PRIVATE geomask_api geomask_engine)
endforeach()
