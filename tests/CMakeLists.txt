# The test suite, all through CTest. Labels:
#   unit     fast C++ tests (GoogleTest)
#   cli      the glider command line end to end (emits, builds and runs C)
#   lit      pass tests: IR text in, glider opt, CHECK lines out (tests/lit)
#   torch    regenerates the PyTorch fixtures; needs Debian's python3-torch (not in the
#            default run: `ctest -L torch`)
find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(glider_unit_tests
  unit/backend_test.cpp
  unit/bad_input_test.cpp
  unit/differential_test.cpp
  unit/fold_property_test.cpp
  unit/gap8_kernels_test.cpp
  unit/int8_kernels_test.cpp
  unit/interpreter_torch_test.cpp
  unit/ir_test.cpp
  unit/lower_test.cpp
  unit/onnx_test.cpp
  unit/passes_test.cpp
  unit/quantize_test.cpp
  unit/sparsify_test.cpp
  unit/test_util.cpp
  unit/tiling_test.cpp
)
target_link_libraries(glider_unit_tests PRIVATE glider_driver glider_fuzz_support glider_runtime nlohmann_json::nlohmann_json onnx_proto GTest::gtest_main)
target_compile_definitions(glider_unit_tests PRIVATE
  GLIDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GLIDER_BINARY="$<TARGET_FILE:glider>")
add_dependencies(glider_unit_tests glider)
gtest_discover_tests(glider_unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The host int8 kernels against the reference kernels, once per variant the emitted x86
# code can be compiled as (runtime/int8/glider_q8_x86.h); a variant this CPU cannot run
# reports "skipped" (exit 77). The OpenMP build runs with two threads.
find_package(OpenMP COMPONENTS C)
set(GLIDER_Q8X86_VARIANTS portable avx2 avxvnni avx512vnni)
set(GLIDER_Q8X86_FLAGS_portable "")
set(GLIDER_Q8X86_FLAGS_avx2 -mavx2 -mfma)
set(GLIDER_Q8X86_FLAGS_avxvnni -mavx2 -mfma -mavxvnni)
set(GLIDER_Q8X86_FLAGS_avx512vnni -mavx512f -mavx512bw -mavx512vl -mavx512vnni)
if(OpenMP_C_FOUND)
  list(APPEND GLIDER_Q8X86_VARIANTS avx512vnni_openmp)
  set(GLIDER_Q8X86_FLAGS_avx512vnni_openmp ${GLIDER_Q8X86_FLAGS_avx512vnni} ${OpenMP_C_FLAGS})
endif()
foreach(variant ${GLIDER_Q8X86_VARIANTS})
  add_executable(glider_q8_x86_test_${variant} runtime/q8_x86_test.c ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8.c
                                               ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8_x86_conv.c
                                               ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8_x86_dense.c
                                               ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8_x86_dense_cols.c
                                               ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8_x86_dense_csr.c
                                               ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8_x86_pack.c
                                               ${PROJECT_SOURCE_DIR}/runtime/int8/glider_q8_x86_pool.c)
  target_include_directories(glider_q8_x86_test_${variant} PRIVATE ${PROJECT_SOURCE_DIR}/runtime/common
                                                                   ${PROJECT_SOURCE_DIR}/runtime/int8)
  target_compile_options(glider_q8_x86_test_${variant} PRIVATE -Wall -Wextra -Werror ${GLIDER_Q8X86_FLAGS_${variant}})
  set_target_properties(glider_q8_x86_test_${variant} PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
  if(variant MATCHES openmp)
    target_link_libraries(glider_q8_x86_test_${variant} PRIVATE OpenMP::OpenMP_C)
    # split every layer across the threads, however small: the test's layers are
    target_compile_definitions(glider_q8_x86_test_${variant} PRIVATE GLIDER_PARALLEL_MIN_WORK=0)
  endif()
  add_test(NAME runtime.q8_x86_${variant} COMMAND glider_q8_x86_test_${variant})
  set_tests_properties(runtime.q8_x86_${variant} PROPERTIES LABELS unit SKIP_RETURN_CODE 77 ENVIRONMENT OMP_NUM_THREADS=2)
endforeach()

# The training environments: their own binary, as they depend on nothing of the compiler.
add_executable(glider_envs_tests envs/envs_test.cpp)
target_link_libraries(glider_envs_tests PRIVATE glider_envs GTest::gtest_main)
gtest_discover_tests(glider_envs_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The PPO trainer (needs libtorch): GAE, export against the compiler, smoke, resume, learning.
if(TARGET glider_rl)
  add_executable(glider_rl_tests rl/rl_test.cpp)
  target_link_libraries(glider_rl_tests PRIVATE glider_rl glider_passes glider_frontend GTest::gtest_main)
  # The data-parallel tests run two glider-rl processes.
  target_compile_definitions(glider_rl_tests PRIVATE GLIDER_RL_BINARY="$<TARGET_FILE:glider-rl>")
  add_dependencies(glider_rl_tests glider-rl)
  gtest_discover_tests(glider_rl_tests PROPERTIES LABELS unit TIMEOUT 900 DISCOVERY_TIMEOUT 120)
endif()

# CLI tests: each script gets the glider binary and a scratch directory.
foreach(script IN ITEMS
    acceptance_int8
    acceptance_paper_259x195
    bad_input_matrix
    compile_deterministic
    golden_detects_corruption
    gap8_golden
    gap8_project
    gap8_runtime_checks
    int8_no_float
    onnx_golden
    run_and_errors
    sim_report
    sparse_fc
    sweep
    tune_paper_sizes
    x86_kernel_variants)
  add_test(NAME cli.${script}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/${script}.sh $<TARGET_FILE:glider> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/${script})
  set_tests_properties(cli.${script} PROPERTIES LABELS cli TIMEOUT 600)
endforeach()

# The 20 sweep models x {gap8, rv32} x {blocking, overlapped}: too long for the default suite.
add_test(NAME long.gap8_sweep_golden
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/gap8_sweep_golden.sh $<TARGET_FILE:glider> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/gap8_sweep_golden)
set_tests_properties(long.gap8_sweep_golden PROPERTIES LABELS long TIMEOUT 7200)

add_test(NAME cli.calibration_travels
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/calibration_travels.sh $<TARGET_FILE:glider> $<TARGET_FILE:glider-rl> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/calibration_travels)
set_tests_properties(cli.calibration_travels PROPERTIES LABELS cli TIMEOUT 600)

add_test(NAME cli.rl_language_probes
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/rl_language_probes.sh $<TARGET_FILE:glider-rl> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/rl_language_probes)
set_tests_properties(cli.rl_language_probes PROPERTIES LABELS cli TIMEOUT 300)

add_test(NAME cli.rl_render
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/rl_render.sh $<TARGET_FILE:glider-rl> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/rl_render)
set_tests_properties(cli.rl_render PROPERTIES LABELS cli TIMEOUT 300)

if(TARGET glider_rl)
  add_test(NAME cli.rl_train_eval
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/rl_train_eval.sh $<TARGET_FILE:glider-rl> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/rl_train_eval)
  set_tests_properties(cli.rl_train_eval PROPERTIES LABELS "cli;rl" TIMEOUT 600)
  add_test(NAME cli.rl_kill_resume
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/rl_kill_resume.sh $<TARGET_FILE:glider-rl> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/rl_kill_resume)
  set_tests_properties(cli.rl_kill_resume PROPERTIES LABELS "cli;rl" TIMEOUT 600)
  add_test(NAME cli.rl_previous_action
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/rl_previous_action.sh $<TARGET_FILE:glider> $<TARGET_FILE:glider-rl> ${CMAKE_CURRENT_BINARY_DIR}/cli_work/rl_previous_action)
  set_tests_properties(cli.rl_previous_action PROPERTIES LABELS "cli;rl" TIMEOUT 600)
endif()

add_test(NAME torch.regenerate_onnx_fixtures
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/onnx/check_fixtures_regenerate.sh ${CMAKE_CURRENT_BINARY_DIR}/onnx_regen)
set_tests_properties(torch.regenerate_onnx_fixtures PROPERTIES LABELS torch TIMEOUT 600)

add_test(NAME torch.export_helper
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/onnx/export_helper_test.py ${CMAKE_CURRENT_BINARY_DIR}/export_helper)
set_tests_properties(torch.export_helper PROPERTIES LABELS torch TIMEOUT 300
                     ENVIRONMENT "GLIDER=$<TARGET_FILE:glider>")

add_test(NAME torch.regenerate_fixture
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/golden/check_fixture_regenerates.sh ${CMAKE_CURRENT_BINARY_DIR}/torch_regen)
set_tests_properties(torch.regenerate_fixture PROPERTIES LABELS torch TIMEOUT 600)

# Pass tests, lit style (tests/lit/lit.py): each tests/lit/*.ir holds its input IR, the
# glider commands and the expected output as CHECK lines.
file(GLOB GLIDER_LIT_CASES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lit/*.ir)
foreach(case ${GLIDER_LIT_CASES})
  get_filename_component(case_file ${case} NAME)
  string(REGEX REPLACE "\\.ir$" "" case_name ${case_file})
  add_test(NAME lit.${case_name}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/lit/lit.py $<TARGET_FILE:glider> ${case}
                   ${CMAKE_CURRENT_BINARY_DIR}/lit_work/${case_name})
  set_tests_properties(lit.${case_name} PROPERTIES LABELS lit TIMEOUT 300)
endforeach()

# No function over 150 lines in the compiler and the companion module
# (scripts/longest_functions.py; `--top 20` lists the longest).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME lint.function_length
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/longest_functions.py --max 150
                 backends passes tools frontend ir support models
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(lint.function_length PROPERTIES LABELS unit TIMEOUT 120)
