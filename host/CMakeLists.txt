# The portable engine and CPU backend (Eigen/OpenMP). Sources are listed per module in
# <module>/sources.cmake, explicitly (no GLOB). The CPU solvers are header-only templates in the
# public tree (include/miso/solvers/: miso/register_task.hpp instantiates them for a user's task).
set(MISO_HOST_SOURCES)
foreach(module core tasks nn io eval datagen planner)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${module}/sources.cmake)
endforeach()

add_library(miso_host STATIC ${MISO_HOST_SOURCES})
target_include_directories(miso_host
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${MISO_INCLUDE_ROOTS}/host>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(miso_host PROPERTIES EXPORT_NAME miso)
add_library(miso::miso ALIAS miso_host)
target_link_libraries(miso_host PUBLIC miso_kernels Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_compile_options(miso_host PRIVATE -Wall -Wextra)
# Bit-for-bit determinism and CPU/GPU agreement: no fast-math contractions on the host.
target_compile_options(miso_host PUBLIC -ffp-contract=off)

# MuJoCo (Debian's libmujoco-dev): the reacher's analytic arm tested against it, and its
# `--plant mujoco` (host/tasks/reacher_mujoco.hpp). Without it that test skips and the plant is absent.
set(MISO_MUJOCO "AUTO" CACHE STRING "MuJoCo for the reacher's test and plant: AUTO (wherever found), ON, OFF")
set_property(CACHE MISO_MUJOCO PROPERTY STRINGS AUTO ON OFF)
set(MISO_WITH_MUJOCO OFF)
if(MISO_MUJOCO STREQUAL "ON")
  find_package(mujoco REQUIRED)
elseif(MISO_MUJOCO STREQUAL "AUTO")
  find_package(mujoco QUIET)
endif()
if(TARGET mujoco::mujoco AND NOT MISO_MUJOCO STREQUAL "OFF")
  # Debian's mujocoConfig.cmake names /usr/include/libqhull_r/ without depending on libqhull-dev,
  # and CMake refuses an imported target with a missing include directory: keep the ones present.
  get_target_property(_mj_dirs mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
  set(_mj_present)
  foreach(_d IN LISTS _mj_dirs)
    if(EXISTS "${_d}")
      list(APPEND _mj_present "${_d}")
    endif()
  endforeach()
  set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_mj_present}" IMPORTED_GLOBAL TRUE)  # tests/ link it too
  set(MISO_WITH_MUJOCO ON)
  target_link_libraries(miso_host PRIVATE mujoco::mujoco)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/tasks/reacher_mujoco.cpp PROPERTIES COMPILE_DEFINITIONS MISO_HAVE_MUJOCO=1)
endif()
set(MISO_WITH_MUJOCO ${MISO_WITH_MUJOCO} PARENT_SCOPE)  # tests/ and the installed package's config
message(STATUS "miso: MuJoCo ${MISO_WITH_MUJOCO} (MISO_MUJOCO=${MISO_MUJOCO})")
include(${CMAKE_CURRENT_SOURCE_DIR}/dist/sources.cmake)  # miso_dist (MPI; NCCL added by cuda/) stands on miso_host
