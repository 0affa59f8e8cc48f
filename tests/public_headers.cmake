# Every public header compiles alone, with only the public include roots on the path: host/include
# and python_free_tools/include ("miso/..."), the kernels/ layer ("kernels/...", installed beside them)
# and the third-party packages an installed miso hands its users (Eigen, nlohmann_json, OpenMP). A
# public header that includes a private one ("host/...", "python_free_tools/...") breaks this build.
# The headers are globbed, unlike sources, so that a header added later is checked without anyone
# remembering to list it.
file(GLOB_RECURSE MISO_PUBLIC_HEADERS CONFIGURE_DEPENDS RELATIVE ${CMAKE_SOURCE_DIR}/host/include
     ${CMAKE_SOURCE_DIR}/host/include/miso/*.hpp)
file(GLOB_RECURSE MISO_PUBLIC_TOOL_HEADERS CONFIGURE_DEPENDS RELATIVE ${CMAKE_SOURCE_DIR}/python_free_tools/include
     ${CMAKE_SOURCE_DIR}/python_free_tools/include/miso/*.hpp)
set(MISO_PUBLIC_HEADER_CHECKS)
foreach(h IN LISTS MISO_PUBLIC_HEADERS MISO_PUBLIC_TOOL_HEADERS)
  string(MAKE_C_IDENTIFIER ${h} id)
  set(src ${CMAKE_CURRENT_BINARY_DIR}/public_headers/${id}.cpp)
  file(CONFIGURE OUTPUT ${src} CONTENT "#include \"${h}\"\n#include \"${h}\"  // twice: the include guard\n")
  list(APPEND MISO_PUBLIC_HEADER_CHECKS ${src})
endforeach()
add_library(miso_public_headers_check OBJECT ${MISO_PUBLIC_HEADER_CHECKS})
target_include_directories(miso_public_headers_check PRIVATE ${CMAKE_SOURCE_DIR}/host/include
                           ${CMAKE_SOURCE_DIR}/python_free_tools/include ${MISO_INCLUDE_ROOTS}/kernels)
target_link_libraries(miso_public_headers_check PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
target_compile_options(miso_public_headers_check PRIVATE -Wall -Wextra)
