# glider_frontend: readers and writers of model files (native JSON + safetensors), image
# files, the ONNX importer (Debian libonnx-dev + protobuf), and the randomly initialised
# reference architectures. Depends on glider_ir.
add_library(glider_frontend STATIC
  architectures.cpp
  image_io.cpp
  load.cpp
  native/model_io.cpp
  npy.cpp
  native/safetensors.cpp
  onnx/const_fold.cpp
  onnx/onnx_import.cpp
  target_desc.cpp
)
target_link_libraries(glider_frontend PUBLIC glider_ir PRIVATE nlohmann_json::nlohmann_json PNG::PNG onnx_proto protobuf::libprotobuf)
