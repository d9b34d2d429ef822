// fold_vector_map_into_fc: FC1 reads concat(image_features, text_embedding), and
// W·[x; e_k] + b = W_img·x + (W_txt·e_k + b). When e_k comes from a vector map, the
// bracket is a constant per instruction, so the pass replaces concat + dense by one
// `dense_bias_table` node (W_img, a [I, N] bias table, the instruction id): the text
// branch then costs no MACs at inference. Other inputs of the concat (a model that reads
// its previous action concatenates a vector map of the previous_action input) stay
// activations: W_img then holds their columns too, after the image's, and the dense node
// reads a concat of them.
#pragma once

#include <string>

#include "ir/graph.h"

namespace glider::passes {

enum class FoldPolicy {
  Cost,    // fold unless the bias table would take more memory than W_txt plus the map
  Always,  // fold whenever the pattern matches
  Never,
};

struct FoldVectorMapOptions {
  FoldPolicy policy = FoldPolicy::Cost;
};

// Returns the folded graph; if no concat -> dense reads a vector map (or the policy
// declines), sets *why_not and returns the input unchanged.
ir::Graph fold_vector_map_into_fc(const ir::Graph& graph, const FoldVectorMapOptions& options,
                                  std::string* why_not = nullptr);

}  // namespace glider::passes
