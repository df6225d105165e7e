# examples/host.c built against an installed Reflex through its CMake package:
#
#   cmake -S bindings/c/examples/cmake -B build -DCMAKE_PREFIX_PATH=<install prefix>
#   cmake --build build && build/host --self-test assets/robots/reflex_arm6.urdf
#
# (`make -C bindings/c cmake-test PREFIX=<install prefix>` does this for both targets.)
cmake_minimum_required(VERSION 3.16)
project(reflex_host LANGUAGES C)

find_package(reflex 0.1 REQUIRED)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

add_executable(host ../host.c)
target_link_libraries(host PRIVATE reflex::reflex m)

add_executable(host_static ../host.c)
target_link_libraries(host_static PRIVATE reflex::reflex_static m)
