# Subcommand sources: list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/<cmd>.cpp)
