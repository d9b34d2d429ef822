// Randomly initialised models of the architectures glider is built for, so the compiler
// can be exercised before trained ones exist (`glider init-model`).
//
//  paper    the seed paper's policy: Embedding(V, 32) -> GRU(D) over the instruction;
//           conv 32@8x8/4, 64@4x4/2, 64@3x3/1, each + ReLU, on the HWC image; flatten;
//           concat with the GRU's last hidden state; FC 512 + ReLU; action head; value head.
//  minigrid a small CNN for Mini-Grid views: a 7x7 symbolic view, or an RGB view of 7x7
//           tiles (e.g. 56x56), whose first conv has kernel = stride = the tile size;
//           then conv 16@2x2, maxpool 2x2, conv 32@2x2, conv 64@2x2; FC 64 + ReLU.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::frontend {

struct ArchOptions {
  std::string arch = "paper";            // "paper" or "minigrid"
  int64_t image_width = 64;              // pixels (or cells for a symbolic view)
  int64_t image_height = 48;
  int64_t channels = 3;                  // image channels (HWC)
  int64_t text_dim = 128;                // GRU hidden width = instruction-embedding width
  int64_t word_dim = 32;                 // word-embedding width
  std::vector<std::string> instructions; // empty: the architecture's default set
  int64_t actions = 0;                   // 0: the architecture's default action set
  uint64_t seed = 0;                     // weights are a pure function of the options
};

ir::Graph make_model(const ArchOptions& options);

// The default instruction set for an architecture (the seed paper's
// Table 1, extended with paraphrases): "minigrid" -> Mini-Grid go-to-door; "paper" -> the drone's.
std::vector<std::string> default_instructions(const std::string& arch);

// Reads an instruction file: one per line; blank lines and lines starting with '#' skipped.
std::vector<std::string> read_instruction_file(const std::string& path);

}  // namespace glider::frontend
