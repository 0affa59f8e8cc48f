# Sources of host/nn (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/layers.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/transformer.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/model_file.cpp ${CMAKE_CURRENT_LIST_DIR}/model_forward.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/losses.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/scaler.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/adamw.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/trainer.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/predictor.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/toy.cpp)
# Opt-in: AVX2 + FMA for the Transformer's matrix products (about 1.6x faster forward and training on
# the project's 2-core EPYC; bench/results/nn_cpu_2026-12-14.md). Off by default: the binary would then
# need an AVX2 CPU, and FMA changes the rounding of the products (tests allow for it).
option(MISO_NN_AVX2 "Compile host/nn's products with -mavx2 -mfma" OFF)
if(MISO_NN_AVX2)
  set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/layers.cpp ${CMAKE_CURRENT_LIST_DIR}/transformer.cpp
                              PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endif()
