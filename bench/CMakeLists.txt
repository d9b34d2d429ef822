# Benchmarks: built with the project, run by hand (never as timed tests).
add_executable(glider_bench_tuners tiling/compare_tuners.cpp)
target_link_libraries(glider_bench_tuners PRIVATE glider_passes glider_frontend)
target_compile_definitions(glider_bench_tuners PRIVATE GLIDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

find_package(benchmark REQUIRED)
add_executable(glider_bench_envs envs/env_steps.cpp)
target_link_libraries(glider_bench_envs PRIVATE glider_envs benchmark::benchmark)
