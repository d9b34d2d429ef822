# glider_support: helpers shared by the compiler and models/ (README.md). Depends on
# nothing of glider; libpng for PNG encoding.
add_library(glider_support STATIC
  file.cpp
  gnuplot.cpp
  npy.cpp
  png.cpp
  process.cpp
)
target_include_directories(glider_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(glider_support PRIVATE PNG::PNG)
