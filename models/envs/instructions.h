// Instruction templates, the vocabulary they span, and sampling.
//
// Each environment names its target by colour; an instruction is a template with a
// "{color}" slot. Two disjoint template sets exist per environment: Train (the paper's
// Table 1 wordings, DESIGN.md section 7) and Heldout (paraphrases a policy never sees in
// training, for generalisation tests). The vocabulary covers both sets, so a held-out
// instruction always tokenises; its new words keep their untrained embeddings.
#pragma once

#include <string>
#include <vector>

namespace glider::envs {

class Rng;

enum class InstructionSplit { Train, Heldout };

struct Instruction {
  std::string text;
  int target = -1;          // index into InstructionSet::colors()
  int index = -1;           // position in InstructionSet::enumerate(split)
  std::vector<int> tokens;  // indices into InstructionSet::vocabulary()
};

class InstructionSet {
 public:
  InstructionSet(std::vector<std::string> colors, std::vector<std::string> train,
                 std::vector<std::string> heldout);

  const std::vector<std::string>& colors() const { return colors_; }
  const std::vector<std::string>& templates(InstructionSplit split) const {
    return split == InstructionSplit::Train ? train_ : heldout_;
  }
  // Sorted unique words of every instruction of both splits; index 0 is "<pad>".
  const std::vector<std::string>& vocabulary() const { return vocabulary_; }
  // Longest instruction, in tokens.
  int max_tokens() const { return max_tokens_; }

  // Every instruction of a split, template-major: enumerate(s)[t * colors + c].
  std::vector<std::string> enumerate(InstructionSplit split) const;
  // Instruction `template_index` of `split` naming colour `color` (precomputed: no allocation).
  const Instruction& make(InstructionSplit split, int template_index, int color) const;
  // A uniformly drawn template of `split` naming colour `color`.
  const Instruction& sample(Rng& rng, InstructionSplit split, int color) const;
  // Lower-cases and splits on spaces; throws std::invalid_argument naming an unknown word.
  std::vector<int> tokenize(const std::string& text) const;

 private:
  std::vector<std::string> colors_, train_, heldout_, vocabulary_;
  std::vector<Instruction> made_[2];  // every instruction of each split, in enumerate() order
  int max_tokens_ = 0;
};

const InstructionSet& gotodoor_instructions();
const InstructionSet& boxroom_instructions();
const InstructionSet& drone_instructions();

}  // namespace glider::envs
