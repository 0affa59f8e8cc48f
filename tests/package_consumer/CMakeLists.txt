# A project outside the miso tree that uses an installed miso (CI: .ci/run installs to a temporary
# prefix, then configures this with -DCMAKE_PREFIX_PATH=<prefix> and runs the program).
cmake_minimum_required(VERSION 3.20)
project(miso_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(miso 0.1 REQUIRED)
add_executable(miso_consumer consumer.cpp)
target_link_libraries(miso_consumer PRIVATE miso::miso)
