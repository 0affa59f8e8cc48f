# GoogleTest suites, one executable per module (tests/<path> mirrors the source tree).
find_package(GTest REQUIRED)
include(GoogleTest)
add_library(miso_test_common INTERFACE)
target_include_directories(miso_test_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(miso_test_common INTERFACE miso_host GTest::gtest GTest::gtest_main)
# The reference implementations' fixtures live beside the checkout (../shared/fixtures); a clone elsewhere
# names them with -DMISO_FIXTURES_DIR=<path>.
set(MISO_FIXTURES_DIR "${CMAKE_SOURCE_DIR}/../shared/fixtures" CACHE PATH "folder of the reference fixtures (../shared/fixtures)")
if(NOT EXISTS "${MISO_FIXTURES_DIR}")
  message(WARNING "MISO_FIXTURES_DIR '${MISO_FIXTURES_DIR}' does not exist: the fixture tests will fail (set -DMISO_FIXTURES_DIR=<path to shared/fixtures>)")
endif()
target_compile_definitions(miso_test_common INTERFACE MISO_FIXTURES_DIR="${MISO_FIXTURES_DIR}")

# miso_add_test(name SOURCES...): one test executable, every TEST discovered by ctest.
function(miso_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE miso_test_common)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

foreach(module core tasks solvers nn io eval datagen planner dist)
  include(${CMAKE_CURRENT_SOURCE_DIR}/host/${module}/tests.cmake)
endforeach()
include(${CMAKE_CURRENT_SOURCE_DIR}/python_free_tools/tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/public_headers.cmake)
if(TARGET miso_cuda)
  include(${CMAKE_CURRENT_SOURCE_DIR}/cuda/tests.cmake OPTIONAL)
endif()
