# Problem math written once for both backends (MISO_HD functions, plain arrays, no CUDA header, no Eigen).
add_library(miso_kernels INTERFACE)
target_include_directories(miso_kernels INTERFACE ${MISO_INCLUDE_ROOTS}/kernels)
target_compile_features(miso_kernels INTERFACE cxx_std_17)
