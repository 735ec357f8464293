# `geomask`: the offline command over the engine (and api/ for JSON).
file(GLOB GM_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_executable(geomask ${GM_CLI_SOURCES})
target_link_libraries(geomask PRIVATE geomask_api geomask_engine)
