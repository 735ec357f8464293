# Benchmark programs: each prints figures (never asserts on time). bench_<name>.c -> bench_<name>.
file(GLOB GM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.c)
foreach(src ${GM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  # tests/support/reference.c: the reference geometry and in-memory field cache the tests use
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/util.c
                 ${CMAKE_SOURCE_DIR}/tests/support/reference.c)
  if(name STREQUAL "bench_table1") # its moved pins
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/walk.c)
  endif()
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/engine
                             ${CMAKE_SOURCE_DIR}/tests/support
                             ${CHOLMOD_INCLUDE_DIR})
  target_compile_definitions(${name} PRIVATE GM_SHARED_DATA_DIR="${GM_SHARED_DATA}")
  target_link_libraries(${name} PRIVATE geomask_api geomask_engine)
  if(name STREQUAL "bench_table1" AND TARGET geomaskd AND CURL_FOUND AND GM_BUILD_TESTS)
    # the moved-pin job through a real geomaskd (daemon.c): the tests' daemon and HTTP helpers
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/daemon.c)
    target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests
                               ${CMAKE_SOURCE_DIR}/tests/integration)
    target_compile_definitions(${name} PRIVATE GM_BENCH_DAEMON=1
                               GM_BINARY_DIR="${CMAKE_BINARY_DIR}"
                               GM_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
    target_link_libraries(${name} PRIVATE gm_test_support PkgConfig::CURL)
    add_dependencies(${name} geomaskd)
  endif()
  if(name STREQUAL "bench_farm")
    # the store and the farm: the daemon, the tests' cluster and HTTP helpers
    if(TARGET geomaskd AND CURL_FOUND AND GM_BUILD_TESTS)
      target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests
                                 ${CMAKE_SOURCE_DIR}/tests/integration)
      target_compile_definitions(${name} PRIVATE GM_BINARY_DIR="${CMAKE_BINARY_DIR}"
                                 GM_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
      target_link_libraries(${name} PRIVATE geomaskd_store gm_test_support PkgConfig::CURL
                            PkgConfig::PQ)
      add_dependencies(${name} geomaskd)
    else()
      set_target_properties(${name} PROPERTIES EXCLUDE_FROM_ALL ON)
    endif()
  endif()
endforeach()
