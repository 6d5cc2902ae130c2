# A program of another project using an installed vlight (README "vlight from C++"):
#   cmake -S samples/cpp_consumer -B build-consumer -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build-consumer
cmake_minimum_required(VERSION 3.25)
project(vlight_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(vlight 0.1 CONFIG REQUIRED)
add_executable(relight main.cpp)
target_link_libraries(relight PRIVATE vlight::lightfield)
