// Instruction templates, the vocabulary they span, and sampling.
//
// Each environment names its target by colour; an instruction is a template with a
// "{color}" slot. Three disjoint template sets exist per environment: Train (the paper's
// Table 1 wordings), Heldout (paraphrases a policy never sees in
// training, which change only non-colour words within the vocabulary) and Novel
// (completely different instructions: other verbs, nouns and word order, "the red ball:
// head there", after the paper's test with unseen instructions). The vocabulary covers
// Train and Heldout, so a held-out instruction always tokenises (its new words keep their
// untrained embeddings); Novel words outside it map to id 0, the unknown token.
#pragma once

#include <string>
#include <vector>

namespace glider::envs {

class Rng;

enum class InstructionSplit { Train, Heldout, Novel };

struct Instruction {
  std::string text;
  int target = -1;          // index into InstructionSet::colors()
  int index = -1;           // position in InstructionSet::enumerate(split)
  std::vector<int> tokens;  // indices into InstructionSet::vocabulary()
};

class InstructionSet {
 public:
  InstructionSet(std::vector<std::string> colors, std::vector<std::string> train,
                 std::vector<std::string> heldout, std::vector<std::string> novel);

  const std::vector<std::string>& colors() const { return colors_; }
  const std::vector<std::string>& templates(InstructionSplit split) const {
    return split == InstructionSplit::Train ? train_ : split == InstructionSplit::Heldout ? heldout_ : novel_;
  }
  // Sorted unique words of every Train and Heldout instruction; index 0 is "<pad>" (which
  // the exported model calls "<unk>").
  const std::vector<std::string>& vocabulary() const { return vocabulary_; }
  // Longest Train or Heldout instruction, in tokens.
  int max_tokens() const { return max_tokens_; }

  // Every instruction of a split, template-major: enumerate(s)[t * colors + c].
  std::vector<std::string> enumerate(InstructionSplit split) const;
  // Instruction `template_index` of `split` naming colour `color` (precomputed: no allocation).
  const Instruction& make(InstructionSplit split, int template_index, int color) const;
  // A uniformly drawn template of `split` naming colour `color`.
  const Instruction& sample(Rng& rng, InstructionSplit split, int color) const;
  // Lower-cases and splits on spaces; throws std::invalid_argument naming an unknown word.
  std::vector<int> tokenize(const std::string& text) const;
  // The same with unknown words mapped to id 0 (the Novel split's tokens).
  std::vector<int> tokenize_lenient(const std::string& text) const;

 private:
  std::vector<std::string> colors_, train_, heldout_, novel_, vocabulary_;
  std::vector<Instruction> made_[3];  // every instruction of each split, in enumerate() order
  int max_tokens_ = 0;
};

const InstructionSet& gotodoor_instructions();
const InstructionSet& boxroom_instructions();
const InstructionSet& drone_instructions();
// The drone's, with "highest" and "lowest" beside the colours (drone-relations).
const InstructionSet& drone_relations_instructions();

// "train", "heldout", "novel".
const char* split_name(InstructionSplit split);

}  // namespace glider::envs
