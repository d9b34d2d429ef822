// Helpers shared by the unit tests.
#pragma once

#include <string>

#include "ir/graph.h"

namespace glider::testing {

// Path of a file in the source tree, e.g. source_path("tests/golden/torch_small/model.json").
std::string source_path(const std::string& relative);

// A fresh scratch directory for one test.
std::string scratch_dir(const std::string& name);

// A small paper-architecture model (64x48 image, text width 16), seeded.
ir::Graph small_paper_model(uint64_t seed = 3);

// Runs `fn`, expecting a UserError whose message contains every one of `parts`;
// returns the message (gtest-fails otherwise).
template <typename Fn>
std::string expect_user_error(Fn&& fn, std::initializer_list<const char*> parts);

}  // namespace glider::testing

#include "tests/unit/test_util_inl.h"
