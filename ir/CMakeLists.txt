# glider_ir: the graph IR, its op registry, printer, parser, verifier and the float
# reference interpreter. Depends on Eigen only.
add_library(glider_ir STATIC
  analysis.cpp
  graph.cpp
  interpreter.cpp
  ops.cpp
  parser.cpp
  printer.cpp
  support.cpp
  verifier.cpp
)
target_include_directories(glider_ir PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(glider_ir PUBLIC Eigen3::Eigen glider_support)
