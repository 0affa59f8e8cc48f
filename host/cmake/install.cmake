# `cmake --install`: headers, libraries, the `miso` tool, the bundled models and a CMake package, so
# that another project can `find_package(miso)` and link miso::miso (CPU engine), miso::tool (the
# CLI as a library) and, where built, miso::cuda. Included from the top-level CMakeLists.txt.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Headers keep the paths the sources include them by: "miso/...", "kernels/...", "host/...", "cuda/...".
install(DIRECTORY host/include/miso python_free_tools/include/miso DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY kernels DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(DIRECTORY host DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp"
        PATTERN "include" EXCLUDE PATTERN "cmake" EXCLUDE)
set(MISO_EXPORTED_TARGETS miso_kernels miso_host miso_dist miso_tool)
if(TARGET miso_cuda)
  install(DIRECTORY cuda DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h" PATTERN "*.cuh"
          PATTERN "*.hpp")
  list(APPEND MISO_EXPORTED_TARGETS miso_cuda_train miso_cuda)
endif()
install(TARGETS ${MISO_EXPORTED_TARGETS} EXPORT misoTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS miso RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The tool looks for <bin>/../share/miso/models before the source tree (python_free_tools/models.cpp).
install(DIRECTORY python_free_tools/models DESTINATION ${CMAKE_INSTALL_DATADIR}/miso)

set(MISO_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/miso)
install(EXPORT misoTargets NAMESPACE miso:: DESTINATION ${MISO_CMAKE_DIR})
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/misoConfig.cmake.in ${CMAKE_BINARY_DIR}/misoConfig.cmake
                              INSTALL_DESTINATION ${MISO_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/misoConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/misoConfig.cmake ${CMAKE_BINARY_DIR}/misoConfigVersion.cmake
        DESTINATION ${MISO_CMAKE_DIR})
