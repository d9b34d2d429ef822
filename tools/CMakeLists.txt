# The command-line driver. glider_driver holds the commands (so tests can call them);
# the executable only parses arguments. Depends on every compiler layer.
add_library(glider_driver STATIC
  glider/commands.cpp
  glider/golden.cpp
  glider/process.cpp
  glider/session.cpp
  glider/sim_report.cpp
  glider/tiles_file.cpp
)
target_include_directories(glider_driver PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(glider_driver PRIVATE GLIDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(glider_driver PUBLIC glider_backends glider_passes glider_frontend glider_ir
                                     PRIVATE nlohmann_json::nlohmann_json glider_runtime_embedded)

add_executable(glider glider/main.cpp)
target_link_libraries(glider PRIVATE glider_driver CLI11::CLI11)
target_compile_definitions(glider PRIVATE GLIDER_VERSION="${PROJECT_VERSION}")

# glider-rl: the companion module's driver (environments, training, evaluation).
# eval runs the compiler's reference interpreters and its emitted code, so the tool (not
# models/) links the compiler.
add_executable(glider-rl glider-rl/main.cpp glider-rl/eval.cpp glider-rl/render.cpp)
target_include_directories(glider-rl PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(glider-rl PRIVATE glider_envs glider_driver CLI11::CLI11 ${CMAKE_DL_LIBS})
if(TARGET glider_rl)
  target_link_libraries(glider-rl PRIVATE glider_rl)
  target_compile_definitions(glider-rl PRIVATE GLIDER_HAVE_RL=1)
endif()
