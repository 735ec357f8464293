# Every test is an executable registered with ctest. Files are found by folder:
#   unit/test_*.c         label unit         (fast, no shared data needed)
#   accuracy/test_*.c     label accuracy     (numerical ground truth; heavier)
#   data/test_*.c         label data         (../shared/data; skip with 77 when absent)
#   integration/test_*.c  label integration  (a real geomaskd, driven with libcurl)
# A test may exit 77 to report "skipped".
function(gm_add_tests dir label timeout)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.c)
  foreach(src ${srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                               ${CMAKE_SOURCE_DIR}/engine ${CHOLMOD_INCLUDE_DIR})
    target_compile_definitions(${name} PRIVATE
      GM_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
      GM_SHARED_DATA_DIR="${GM_SHARED_DATA}"
      GM_BINARY_DIR="${CMAKE_BINARY_DIR}"
      GM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    target_link_libraries(${name} PRIVATE geomask_api geomask_engine)
    if(label STREQUAL "integration" AND CURL_FOUND)
      target_link_libraries(${name} PRIVATE PkgConfig::CURL)
    endif()
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES LABELS ${label} TIMEOUT ${timeout}
                         SKIP_RETURN_CODE 77)
  endforeach()
endfunction()

gm_add_tests(unit unit 300)
gm_add_tests(accuracy accuracy 1200)
gm_add_tests(data data 1200)
if(CURL_FOUND AND TARGET geomaskd)
  gm_add_tests(integration integration 900)
endif()
