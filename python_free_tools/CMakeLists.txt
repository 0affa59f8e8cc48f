# The `miso` command-line tool: one file per subcommand under commands/.
set(MISO_TOOL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/miso_main.cpp ${CMAKE_CURRENT_SOURCE_DIR}/solver_cli.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/plot/svg.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/commands/sources.cmake)
add_executable(miso ${MISO_TOOL_SOURCES})
target_include_directories(miso PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(miso PRIVATE miso_host CLI11::CLI11)
if(TARGET miso_cuda)
  target_link_libraries(miso PRIVATE miso_cuda)
endif()
target_compile_definitions(miso PRIVATE MISO_BUNDLED_MODELS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
