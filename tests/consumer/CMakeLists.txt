# A program that uses clscatter as an installed package, in C only: the usage
# example of include/clscatter.h and README.md ("Using the library"), which
# tests/check_consumer.cmake builds against an installed tree, with this file
# (find_package) and with pkg-config alone.
cmake_minimum_required(VERSION 3.20)
project(clscatter_consumer C)

find_package(clscatter 0.1 REQUIRED)
add_executable(consumer consumer.c)
target_link_libraries(consumer PRIVATE clscatter::clscatter)
