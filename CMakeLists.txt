cmake_minimum_required(VERSION 3.20)
project(glider VERSION 0.1.0 LANGUAGES C CXX)

# Release unless the user asks otherwise: CI and users measure what they run.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(GLIDER_BUILD_TESTS "Build the test suite" ON)
option(GLIDER_WERROR "Treat compiler warnings as errors" ON)
option(GLIDER_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)

add_compile_options(-Wall -Wextra)
if(GLIDER_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GLIDER_WERROR)
  add_compile_options(-Werror)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)

# Layers, in dependency order: runtime depends on nothing; frontend -> ir <- passes <- backends.
add_subdirectory(runtime)
add_subdirectory(ir)
add_subdirectory(frontend)
add_subdirectory(passes)
add_subdirectory(backends)
add_subdirectory(models/envs)
add_subdirectory(tools)
add_subdirectory(bench)

if(GLIDER_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
