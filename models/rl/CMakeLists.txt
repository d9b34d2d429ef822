# glider_rl: PPO on libtorch (Debian libtorch-dev). Depends on models/envs, and on the
# compiler only through the model format it writes.
add_library(glider_rl STATIC
  export.cpp
  policy_net.cpp
  ppo.cpp
)
target_include_directories(glider_rl PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(glider_rl PUBLIC glider_envs ${TORCH_LIBRARIES} PRIVATE nlohmann_json::nlohmann_json glider_support)
