# The `miso` command-line tool: one file per subcommand under commands/. The subcommands and the
# dispatcher are a library (miso_tool, exported as miso::tool) so that a program with its own tasks
# can register them and run the same tool (include/miso/tool.hpp, examples/unicycle/).
# Subcommands register themselves from static objects, so the library is linked whole-archive.
set(MISO_TOOL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/tool_main.cpp ${CMAKE_CURRENT_SOURCE_DIR}/solver_cli.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/backend_cli.cpp ${CMAKE_CURRENT_SOURCE_DIR}/plot/svg.cpp ${CMAKE_CURRENT_SOURCE_DIR}/bundled_models.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/commands/sources.cmake)
add_library(miso_tool STATIC ${MISO_TOOL_SOURCES})
target_include_directories(miso_tool
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(miso_tool PUBLIC miso_host PRIVATE CLI11::CLI11)
if(TARGET miso_cuda)
  target_link_libraries(miso_tool PUBLIC miso_cuda)
endif()
# Bundled models: the installed copy where there is one, else the source tree (miso::model_path).
target_compile_definitions(miso_tool PRIVATE MISO_BUNDLED_MODELS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
set_target_properties(miso_tool PROPERTIES EXPORT_NAME tool)
add_library(miso::tool ALIAS miso_tool)

add_executable(miso ${CMAKE_CURRENT_SOURCE_DIR}/miso_main.cpp)
target_link_libraries(miso PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,miso_tool>")

add_subdirectory(examples/unicycle)
add_subdirectory(examples/mppi_generic_cartpole)  # MPPI-Generic's cart-pole, H = 100 (issue #15 item 3)
