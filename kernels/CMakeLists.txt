# Problem math written once for both backends (MISO_HD functions, plain arrays, no CUDA header, no Eigen).
add_library(miso_kernels INTERFACE)
target_include_directories(miso_kernels INTERFACE $<BUILD_INTERFACE:${MISO_INCLUDE_ROOTS}/kernels>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(miso_kernels PROPERTIES EXPORT_NAME kernels)
target_compile_features(miso_kernels INTERFACE cxx_std_17)
