# Fuzz targets (fuzz/README.md). Each target is one LLVMFuzzerTestOneInput, linked two ways:
#   glider_fuzz_replay_NAME  always: runs the committed corpus and regression inputs (ctest)
#   glider_fuzz_NAME         with -DGLIDER_FUZZ=ON under clang: the libFuzzer binary that
#                            bench/fuzz/run.sh runs for a set time
set(GLIDER_FUZZ_TARGETS compile const_graph model_json npy onnx safetensors target_desc tiles)

add_library(glider_fuzz_support STATIC const_graph_gen.cpp tiny_model.cpp)
target_link_libraries(glider_fuzz_support PUBLIC glider_driver onnx_proto)
target_compile_definitions(glider_fuzz_support PRIVATE GLIDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

foreach(target ${GLIDER_FUZZ_TARGETS})
  add_executable(glider_fuzz_replay_${target} ${target}.cpp replay_main.cpp)
  target_link_libraries(glider_fuzz_replay_${target} PRIVATE glider_fuzz_support)
  if(GLIDER_BUILD_TESTS)
    set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
      list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
    endif()
    add_test(NAME fuzz.replay_${target} COMMAND glider_fuzz_replay_${target} ${inputs})
    set_tests_properties(fuzz.replay_${target} PROPERTIES LABELS unit TIMEOUT 300)
  endif()
  if(GLIDER_FUZZ)
    add_executable(glider_fuzz_${target} ${target}.cpp)
    target_link_libraries(glider_fuzz_${target} PRIVATE glider_fuzz_support)
    target_link_options(glider_fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
