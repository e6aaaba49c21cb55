# Included by wayfinder_layer_tests(server) with target test_server.
# serve_cli_test.cpp runs the real `wayfinder serve` (SIGINT shutdown, errors).
add_dependencies(test_server wayfinder)

# The page end to end in headless chromium (tests/web/e2e.mjs); skips (77) without
# node, tests/web/node_modules or /usr/bin/chromium.
find_program(WAYFINDER_NODE node)
if(WAYFINDER_NODE)
  add_test(NAME server_web_e2e
           COMMAND ${WAYFINDER_NODE} ${CMAKE_SOURCE_DIR}/tests/web/e2e.mjs
                   $<TARGET_FILE:wayfinder> ${CMAKE_SOURCE_DIR})
else()
  add_test(NAME server_web_e2e COMMAND sh -c "echo 'SKIP: node is not installed'; exit 77")
endif()
set_tests_properties(server_web_e2e PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
