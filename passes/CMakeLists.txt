# glider_passes: graph-to-graph transforms, one file pair each, and the pipeline that
# runs them in order. Depends on glider_ir.
add_library(glider_passes STATIC
  cost_model.cpp
  fold_vector_map_into_fc.cpp
  fuse.cpp
  graph_rewrite.cpp
  gru_to_vector_map.cpp
  kernels.cpp
  lower.cpp
  lowered.cpp
  plan_memory.cpp
  pipeline.cpp
  prune_outputs.cpp
  quantize.cpp
  sparsify.cpp
  tile.cpp
  tuners.cpp
)
find_package(NLopt REQUIRED)
find_library(CXSPARSE_LIBRARY NAMES cxsparse REQUIRED)  # SuiteSparse's CXSparse (Debian libsuitesparse-dev)
target_link_libraries(glider_passes PUBLIC glider_ir PRIVATE NLopt::nlopt ${CXSPARSE_LIBRARY})
