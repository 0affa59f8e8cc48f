# The GPU backend. Only configured when the CUDA language is enabled (see the top-level CMakeLists.txt).
find_package(CUDAToolkit REQUIRED)
set(MISO_CUDA_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/device_info.cu)
add_library(miso_cuda STATIC ${MISO_CUDA_SOURCES})
target_include_directories(miso_cuda PUBLIC ${MISO_INCLUDE_ROOTS}/cuda)
target_link_libraries(miso_cuda PUBLIC miso_host CUDA::cudart)
target_compile_definitions(miso_cuda PUBLIC MISO_HAS_CUDA=1)
target_compile_options(miso_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -fmad=false>)
set_target_properties(miso_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF POSITION_INDEPENDENT_CODE ON)
