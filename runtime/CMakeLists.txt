# glider_runtime: the C99 kernels emitted programs include. Depends on nothing. Built
# here so tests and benchmarks can call the kernels directly; the backends also embed
# the sources (below) and copy them beside the code they emit.
add_library(glider_runtime STATIC f32/glider_f32.c gap8/glider_gap8_q8.c int8/glider_q8.c int8/glider_q8_x86_conv.c int8/glider_q8_x86_dense.c
                                  int8/glider_q8_x86_dense_cols.c int8/glider_q8_x86_dense_csr.c int8/glider_q8_x86_pack.c
                                  int8/glider_q8_x86_pool.c)
target_include_directories(glider_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common ${CMAKE_CURRENT_SOURCE_DIR}/f32
                                                 ${CMAKE_CURRENT_SOURCE_DIR}/gap8 ${CMAKE_CURRENT_SOURCE_DIR}/int8)
set_target_properties(glider_runtime PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)

set(GLIDER_RUNTIME_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/common/glider_types.h
  ${CMAKE_CURRENT_SOURCE_DIR}/gap8/glider_gap8.h
  ${CMAKE_CURRENT_SOURCE_DIR}/gap8/glider_gap8_model.h
  ${CMAKE_CURRENT_SOURCE_DIR}/gap8/glider_gap8_q8.c
  ${CMAKE_CURRENT_SOURCE_DIR}/gap8/glider_gap8_q8.h
  ${CMAKE_CURRENT_SOURCE_DIR}/gap8/glider_xpulp.h
  ${CMAKE_CURRENT_SOURCE_DIR}/sim/glider_sim.c
  ${CMAKE_CURRENT_SOURCE_DIR}/sim/glider_sim.h
  ${CMAKE_CURRENT_SOURCE_DIR}/pmsis_host/pmsis.h
  ${CMAKE_CURRENT_SOURCE_DIR}/pmsis_host/pmsis_host.c
  ${CMAKE_CURRENT_SOURCE_DIR}/f32/glider_f32.c
  ${CMAKE_CURRENT_SOURCE_DIR}/f32/glider_f32.h
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8.c
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8.h
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86.h
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_conv.c
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_dense.c
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_dense_cols.c
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_dense_csr.c
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_internal.h
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_pack.c
  ${CMAKE_CURRENT_SOURCE_DIR}/int8/glider_q8_x86_pool.c
)
string(REPLACE ";" "|" GLIDER_RUNTIME_SOURCES_ARG "${GLIDER_RUNTIME_SOURCES}")
set(GLIDER_EMBEDDED_RUNTIME ${CMAKE_BINARY_DIR}/generated/embedded_runtime.cpp)
add_custom_command(
  OUTPUT ${GLIDER_EMBEDDED_RUNTIME}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${GLIDER_EMBEDDED_RUNTIME} "-DINPUTS=${GLIDER_RUNTIME_SOURCES_ARG}"
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${GLIDER_RUNTIME_SOURCES} ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding the runtime sources into the compiler"
  VERBATIM
)
add_library(glider_runtime_embedded STATIC ${GLIDER_EMBEDDED_RUNTIME})
target_include_directories(glider_runtime_embedded PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
