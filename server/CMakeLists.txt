# geomaskd: the HTTP/JSON job daemon over libmicrohttpd and SQLite or PostgreSQL. The SQL
# migrations (both dialects), the OpenAPI document and the web page are embedded at build
# time, so the installed binary needs no source tree.
file(GLOB GM_MIGRATION_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/migrations/*.sql
     ${CMAKE_SOURCE_DIR}/migrations/postgresql/*.sql)
set(GM_OPENAPI ${CMAKE_SOURCE_DIR}/api/openapi.json)
set(GM_EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/embedded.c)
add_custom_command(
  OUTPUT ${GM_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${GM_EMBEDDED} -DMIGRATIONS_DIR=${CMAKE_SOURCE_DIR}/migrations
          -DOPENAPI=${GM_OPENAPI} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${GM_MIGRATION_FILES} ${GM_OPENAPI} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding migrations and the OpenAPI document"
  VERBATIM)

# The web page (SPEC section 7): web/ and the pinned three.js modules from node_modules
# (tools/deps.sh runs npm ci), embedded with .incbin (server/web_embed.cmake) so that the
# installed daemon serves the page it was built with, from memory. The package.json glob is
# CONFIGURE_DEPENDS: installing node_modules after configuring re-runs this at the next build.
include(${CMAKE_CURRENT_SOURCE_DIR}/web_three.cmake)
file(GLOB_RECURSE GM_WEB_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/web/*)
file(GLOB GM_THREE_PACKAGE CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/node_modules/three/package.json)
set(GM_THREE_DIR "")
set(GM_THREE_SOURCES "")
if(GM_THREE_PACKAGE)
  set(GM_THREE_DIR ${CMAKE_SOURCE_DIR}/node_modules/three)
  file(READ ${GM_THREE_PACKAGE} gm_three_pkg)
  string(REGEX MATCH "\"version\": *\"([^\"]*)\"" _ "${gm_three_pkg}")
  file(READ ${CMAKE_SOURCE_DIR}/package.json gm_pkg)
  string(REGEX MATCH "\"three\": *\"([^\"]*)\"" _ "${gm_pkg}")
  if(NOT CMAKE_MATCH_1 STREQUAL "" AND NOT gm_three_pkg MATCHES "\"version\": *\"${CMAKE_MATCH_1}\"")
    message(WARNING "node_modules/three is not the version package.json pins (${CMAKE_MATCH_1}): "
                    "run tools/deps.sh")
  endif()
  foreach(f ${GM_THREE_FILES})
    list(APPEND GM_THREE_SOURCES ${GM_THREE_DIR}/${f})
  endforeach()
else()
  message(WARNING "node_modules/three is missing: geomaskd's page will lack three.js "
                  "(run tools/deps.sh, which runs npm ci, then build again)")
endif()
set(GM_WEB_EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/web_files.c)
add_custom_command(
  OUTPUT ${GM_WEB_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${GM_WEB_EMBEDDED} -DWEB_DIR=${CMAKE_SOURCE_DIR}/web
          -DTHREE_DIR=${GM_THREE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/web_embed.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web_embed.cmake ${CMAKE_CURRENT_SOURCE_DIR}/web_three.cmake
          ${GM_THREE_PACKAGE} ${GM_WEB_FILES}
  COMMENT "Embedding the web page"
  VERBATIM)
# .incbin reads the files when web_files.c compiles: recompile when one of them changes
set_source_files_properties(${GM_WEB_EMBEDDED} PROPERTIES OBJECT_DEPENDS
                            "${GM_WEB_FILES};${GM_THREE_SOURCES}")

# The store (store.h) as a library of its own, so the benchmarks can drive both backends
# without a daemon. store_sqlite_jobs.inc / store_pg_jobs.inc are #included by their
# backend (the one translation unit that sees sqlite3.h / libpq-fe.h).
add_library(geomaskd_store STATIC store.c store_sqlite.c store_pg.c log.c ${GM_EMBEDDED})
target_include_directories(geomaskd_store PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(geomaskd_store PUBLIC geomask_api PkgConfig::SQLITE PkgConfig::PQ
                      Threads::Threads)

add_executable(geomaskd
  main.c config.c http.c exec.c hub.c blobs.c lru.c cache.c workers.c artifacts.c membudget.c
  backend.c
  metrics.c web.c ${GM_WEB_EMBEDDED})
target_link_libraries(geomaskd PRIVATE geomaskd_store geomask_api geomask_engine PkgConfig::MHD
                      Threads::Threads ${CMAKE_DL_LIBS})
install(TARGETS geomaskd RUNTIME DESTINATION bin)
