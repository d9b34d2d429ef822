#include "models/envs/instructions.h"

#include <algorithm>
#include <cctype>
#include <sstream>
#include <stdexcept>

#include "models/envs/rng.h"

namespace glider::envs {
namespace {

std::string fill(const std::string& tmpl, const std::string& color) {
  const std::string slot = "{color}";
  const size_t at = tmpl.find(slot);
  if (at == std::string::npos) throw std::logic_error("instruction template without {color}: " + tmpl);
  return tmpl.substr(0, at) + color + tmpl.substr(at + slot.size());
}

std::vector<std::string> words_of(const std::string& text) {
  std::string lower = text;
  for (char& ch : lower) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  std::istringstream is(lower);
  std::vector<std::string> out;
  for (std::string w; is >> w;) out.push_back(w);
  return out;
}

}  // namespace

InstructionSet::InstructionSet(std::vector<std::string> colors, std::vector<std::string> train,
                               std::vector<std::string> heldout, std::vector<std::string> novel)
    : colors_(std::move(colors)), train_(std::move(train)), heldout_(std::move(heldout)), novel_(std::move(novel)) {
  std::vector<std::string> words;
  for (const auto* set : {&train_, &heldout_}) {
    for (const std::string& t : *set) {
      for (const std::string& c : colors_) {
        const std::vector<std::string> w = words_of(fill(t, c));
        max_tokens_ = std::max(max_tokens_, static_cast<int>(w.size()));
        words.insert(words.end(), w.begin(), w.end());
      }
    }
  }
  std::sort(words.begin(), words.end());
  words.erase(std::unique(words.begin(), words.end()), words.end());
  vocabulary_.push_back("<pad>");
  vocabulary_.insert(vocabulary_.end(), words.begin(), words.end());
  for (InstructionSplit split : {InstructionSplit::Train, InstructionSplit::Heldout, InstructionSplit::Novel}) {
    const auto& ts = templates(split);
    for (size_t t = 0; t < ts.size(); ++t)
      for (size_t c = 0; c < colors_.size(); ++c) {
        Instruction ins;
        ins.text = fill(ts[t], colors_[c]);
        ins.target = static_cast<int>(c);
        ins.index = static_cast<int>(t * colors_.size() + c);
        ins.tokens = split == InstructionSplit::Novel ? tokenize_lenient(ins.text) : tokenize(ins.text);
        made_[static_cast<int>(split)].push_back(std::move(ins));
      }
  }
}

std::vector<std::string> InstructionSet::enumerate(InstructionSplit split) const {
  std::vector<std::string> out;
  for (const std::string& t : templates(split))
    for (const std::string& c : colors_) out.push_back(fill(t, c));
  return out;
}

const Instruction& InstructionSet::make(InstructionSplit split, int template_index, int color) const {
  const auto& ts = templates(split);
  if (template_index < 0 || template_index >= static_cast<int>(ts.size()) || color < 0 ||
      color >= static_cast<int>(colors_.size()))
    throw std::out_of_range("instruction template or colour index out of range");
  return made_[static_cast<int>(split)][template_index * colors_.size() + color];
}

const Instruction& InstructionSet::sample(Rng& rng, InstructionSplit split, int color) const {
  return make(split, rng.uniform_int(0, static_cast<int>(templates(split).size())), color);
}

std::vector<int> InstructionSet::tokenize(const std::string& text) const {
  std::vector<int> out;
  for (const std::string& w : words_of(text)) {
    const auto it = std::lower_bound(vocabulary_.begin() + 1, vocabulary_.end(), w);
    if (it == vocabulary_.end() || *it != w)
      throw std::invalid_argument("instruction \"" + text + "\": unknown word \"" + w +
                                  "\" (the vocabulary is the words of the environment's templates)");
    out.push_back(static_cast<int>(it - vocabulary_.begin()));
  }
  return out;
}

std::vector<int> InstructionSet::tokenize_lenient(const std::string& text) const {
  std::vector<int> out;
  for (const std::string& w : words_of(text)) {
    const auto it = std::lower_bound(vocabulary_.begin() + 1, vocabulary_.end(), w);
    out.push_back(it == vocabulary_.end() || *it != w ? 0 : static_cast<int>(it - vocabulary_.begin()));
  }
  return out;
}

const char* split_name(InstructionSplit split) {
  switch (split) {
    case InstructionSplit::Train: return "train";
    case InstructionSplit::Heldout: return "heldout";
    case InstructionSplit::Novel: return "novel";
  }
  return "?";
}

// Train sets are the seed paper's Table 1 wordings, each over every
// colour; held-out sets are paraphrases kept out of training; novel sets change verbs,
// nouns and word order (most of their words are outside the vocabulary). Minigrid spells
// "grey".
const InstructionSet& gotodoor_instructions() {
  static const InstructionSet set(
      {"red", "green", "blue", "purple", "yellow", "grey"},
      {"go to the {color} door", "use the {color} door", "go through the {color} door", "open the {color} door"},
      {"walk to the {color} door", "head for the {color} door", "go towards the {color} door"},
      {"the {color} doorway: walk through it", "enter by the {color} entrance", "find a {color} gate and pass",
       "{color} portal please"});
  return set;
}

const InstructionSet& boxroom_instructions() {
  static const InstructionSet set(
      {"red", "blue"},
      {"pick up the {color} box", "go to the {color} box", "lift to the {color} box"},
      {"walk to the {color} box", "move to the {color} box", "pick the {color} box"},
      {"grab the {color} crate", "the {color} container: fetch it", "collect that {color} parcel",
       "{color} package please"});
  return set;
}

const InstructionSet& drone_instructions() {
  static const InstructionSet set(
      {"red", "green", "blue", "yellow"},
      {"fly to the {color} sphere", "aviate towards the {color} sphere", "go to the {color} sphere"},
      {"fly towards the {color} sphere", "aviate to the {color} sphere", "head to the {color} sphere"},
      {"the {color} ball: head there", "navigate toward the {color} orb", "reach that {color} globe now",
       "{color} balloon please"});
  return set;
}

const InstructionSet& drone_relations_instructions() {
  // The drone's templates; the "colour" slot also takes the two heights.
  const InstructionSet& d = drone_instructions();
  static const InstructionSet set({"red", "green", "blue", "yellow", "highest", "lowest"},
                                  d.templates(InstructionSplit::Train), d.templates(InstructionSplit::Heldout),
                                  d.templates(InstructionSplit::Novel));
  return set;
}

}  // namespace glider::envs
