// Writes a trained policy in glider's native model format (docs/model-format.md):
// DIR/model.json + DIR/model.safetensors, atomically and byte-reproducibly. This format is
// the companion module's only link to the compiler.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "models/rl/policy_net.h"

namespace glider::rl {

struct ExportInfo {
  std::string name;                       // the model's name
  std::vector<std::string> vocabulary;    // id -> word; id 0 is written as "<unk>"
  std::vector<std::string> instructions;  // the declared instruction set, in id order
  std::vector<std::string> actions;       // action names, in logit order
};

void export_model(PolicyNet& net, const ExportInfo& info, const std::string& dir);

// The inverse for the weights: sets net's parameters from the tensors export_model writes
// (by their names in model.safetensors, in glider's layouts), e.g. to fine-tune a shipped
// model. Throws std::invalid_argument naming `source`, the tensor and both shapes when one
// is missing or of another shape (another --env, --image, --text-dim or --word-dim).
void import_weights(PolicyNet& net, const std::map<std::string, torch::Tensor>& tensors, const std::string& source);

// Writes `bytes` to `path` through a temporary file and a rename; throws naming the path.
void write_file_atomic(const std::string& path, const std::string& bytes);

}  // namespace glider::rl
