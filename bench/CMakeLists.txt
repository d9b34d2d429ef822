# Benchmarks: built with the project, run by hand (never as timed tests).
add_executable(glider_bench_tuners tiling/compare_tuners.cpp)
target_link_libraries(glider_bench_tuners PRIVATE glider_passes glider_frontend)
target_compile_definitions(glider_bench_tuners PRIVATE GLIDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

find_package(benchmark REQUIRED)
add_executable(glider_bench_envs envs/env_steps.cpp)
target_link_libraries(glider_bench_envs PRIVATE glider_envs benchmark::benchmark)

# rl/profile_training.cpp (docs/training-speed.md): the trainer under libtorch's profiler.
if(TARGET glider_rl)
  add_executable(glider_bench_rl_profile rl/profile_training.cpp)
  target_link_libraries(glider_bench_rl_profile PRIVATE glider_rl)
endif()

# x86/overlap.c (docs/results.md, "Overlapping FC1 with the convolutions"): built here so
# that it keeps compiling; it checks at start that the CPU has AVX-512 VNNI.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_executable(glider_bench_overlap x86/overlap.c)
  target_compile_options(glider_bench_overlap PRIVATE -O2 -Wall -Wextra -Werror -mavx512f -mavx512bw -mavx512vl -mavx512vnni)
  set_target_properties(glider_bench_overlap PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
endif()
