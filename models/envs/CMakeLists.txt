# glider_envs: the training environments. Depends on nothing of the compiler;
# libpng only for the frames people look at.
add_library(glider_envs STATIC
  boxroom.cpp
  drone.cpp
  env.cpp
  gotodoor.cpp
  image.cpp
  instructions.cpp
  planner.cpp
  raster.cpp
  vec_env.cpp
)
target_include_directories(glider_envs PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(glider_envs PRIVATE glider_support)
