// Properties of the ONNX importer's constant evaluator on extreme values.
//
// 1. Arithmetic: every integer op of the evaluator, on pairs drawn from the edge values
//    (0, +-1, INT32/INT64 min and max, 2^31, 2^62, random 64-bit words), gives the exact
//    result (computed here in 128 bits) when it fits the operands' type, and otherwise an
//    error that says it overflows -- never a wrapped value, a trap or undefined behaviour.
// 2. Structure: a few hundred constant subgraphs from the structure-aware generator
//    (fuzz/const_graph_gen.h), injected into a valid policy, import or fail with a
//    UserError; nothing else escapes. GLIDER_FOLD_PROPERTY_SECONDS=S runs it for S seconds
//    instead (the 10-minute UBSan run in docs/reliability.md).
#include <gtest/gtest.h>
#include <onnx/onnx_pb.h>

#include <chrono>
#include <cstdlib>
#include <limits>
#include <random>

#include "frontend/onnx/const_fold.h"
#include "frontend/onnx/onnx_import.h"
#include "fuzz/const_graph_gen.h"
#include "ir/support.h"

namespace glider {
namespace {

using frontend::onnx_fold::Const;
using frontend::onnx_fold::IntType;

constexpr int64_t kMin = std::numeric_limits<int64_t>::min(), kMax = std::numeric_limits<int64_t>::max();

Const scalar(int64_t v, IntType type) {
  Const c;
  c.is_int = true;
  c.i = {v};
  c.int_type = type;
  return c;
}

onnx::NodeProto op_node(const std::string& op) {
  onnx::NodeProto n;
  n.set_op_type(op);
  n.set_name("/p/" + op);
  return n;
}

// The fold's answer: the value, or the error text.
struct Outcome {
  bool ok = false;
  int64_t value = 0;
  std::string error;
};

Outcome fold_ints(const std::string& op, const std::vector<const Const*>& in) {
  Outcome r;
  try {
    const std::vector<Const> out =
        frontend::onnx_fold::fold(op_node(op), in, [](const std::string& what) { user_error(what); });
    r.ok = true;
    r.value = out.at(0).i.at(0);
  } catch (const UserError& e) {
    r.error = e.what();
  }
  return r;
}

bool fits(IntType t, __int128 v) {
  return t == IntType::I64 ? v >= kMin && v <= kMax : v >= INT32_MIN && v <= INT32_MAX;
}

std::string text(__int128 v) {
  if (v >= kMin && v <= kMax) return std::to_string(static_cast<int64_t>(v));
  return v > 0 ? "(above int64)" : "(below int64)";
}

TEST(FoldProperty, IntegerArithmeticIsExactOrAnOverflowError) {
  std::vector<int64_t> edges = {0, 1, -1, 2, -2, 3, INT32_MIN, INT32_MAX, int64_t{1} << 31, int64_t{1} << 32,
                                int64_t{1} << 62, kMax, kMax - 1, kMin, kMin + 1, 3037000499, 3037000500};
  std::mt19937_64 rng(43);
  for (int k = 0; k < 24; ++k) edges.push_back(static_cast<int64_t>(rng()));
  for (int k = 0; k < 8; ++k) edges.push_back(static_cast<int32_t>(rng()));
  int exact = 0, refused = 0;
  for (IntType type : {IntType::I64, IntType::I32}) {
    for (int64_t x : edges) {
      for (int64_t y : edges) {
        if (type == IntType::I32 && (!fits(type, x) || !fits(type, y))) continue;
        const Const a = scalar(x, type), b = scalar(y, type);
        for (const char* op : {"Add", "Sub", "Mul", "Div"}) {
          const std::string o = op;
          const __int128 X = x, Y = y;
          if (o == "Div" && y == 0) continue;  // its own error (OnnxConstFold tests)
          const __int128 want = o == "Add" ? X + Y : o == "Sub" ? X - Y : o == "Mul" ? X * Y : X / Y;
          const Outcome got = fold_ints(o, {&a, &b});
          const std::string where = o + "(" + std::to_string(x) + ", " + std::to_string(y) + ") as " +
                                    frontend::onnx_fold::int_type_name(type);
          if (fits(type, want)) {
            ASSERT_TRUE(got.ok) << where << ": " << got.error;
            ASSERT_EQ(got.value, static_cast<int64_t>(want)) << where;
            ++exact;
          } else {
            ASSERT_FALSE(got.ok) << where << " folded to " << got.value << ", exact " << text(want);
            ASSERT_NE(got.error.find("overflows"), std::string::npos) << where << ": " << got.error;
            ++refused;
          }
        }
      }
      const Const a = scalar(x, type);
      if (type == IntType::I32 && !fits(type, x)) continue;
      const Outcome got = fold_ints("Neg", {&a});
      if (fits(type, -static_cast<__int128>(x))) {
        ASSERT_TRUE(got.ok) << "Neg(" << x << "): " << got.error;
        ASSERT_EQ(got.value, -static_cast<__int128>(x));
      } else {
        ASSERT_NE(got.error.find("overflows"), std::string::npos) << "Neg(" << x << "): " << got.error;
      }
    }
  }
  EXPECT_GT(exact, 1000);
  EXPECT_GT(refused, 100);
}

// Range's element count is ceil((limit - start) / delta), exact in 128 bits; a double
// rounds it (INT64_MIN..INT64_MAX by INT64_MAX holds 3 values).
TEST(FoldProperty, RangeCountsExactlyAtTheEdges) {
  const std::vector<int64_t> edges = {0, 1, -1, 5, -5, INT32_MAX, kMax, kMin, kMax / 2, kMin / 2, int64_t{1} << 50};
  for (int64_t s : edges) {
    for (int64_t l : edges) {
      for (int64_t d : edges) {
        if (d == 0) continue;
        const __int128 span = static_cast<__int128>(l) - s;
        __int128 count = 0;
        if ((span > 0 && d > 0) || (span < 0 && d < 0)) {
          count = span / d;
          if (count * d != span) ++count;
        }
        const Const a = scalar(s, IntType::I64), b = scalar(l, IntType::I64), c = scalar(d, IntType::I64);
        try {
          const std::vector<Const> out = frontend::onnx_fold::fold(op_node("Range"), {&a, &b, &c},
                                                                   [](const std::string& what) { user_error(what); });
          ASSERT_EQ(static_cast<__int128>(out[0].i.size()), count) << "Range(" << s << ", " << l << ", " << d << ")";
          for (size_t k = 0; k < out[0].i.size(); ++k)
            ASSERT_EQ(out[0].i[k], s + static_cast<__int128>(k) * d) << "Range(" << s << ", " << l << ", " << d << ")[" << k << "]";
        } catch (const UserError& e) {
          ASSERT_GT(count, frontend::onnx_fold::kMaxFoldedElements) << "Range(" << s << ", " << l << ", " << d << "): " << e.what();
        }
      }
    }
  }
}

TEST(FoldProperty, InjectedConstantSubgraphsImportOrFailWithAUserError) {
  // The base policy imports as it is: the injected nodes are what is tested.
  {
    onnx::ModelProto m = fuzz::base_policy();
    std::string bytes;
    m.SerializeToString(&bytes);
    frontend::parse_onnx(std::vector<uint8_t>(bytes.begin(), bytes.end()), "/nonexistent/base.onnx");
  }
  const char* env = std::getenv("GLIDER_FOLD_PROPERTY_SECONDS");
  const double seconds = env ? std::atof(env) : 0;
  const auto start = std::chrono::steady_clock::now();
  int imported = 0, refused = 0, overflow = 0;
  for (uint64_t seed = 1;; ++seed) {
    if (seconds > 0 ? std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > seconds : seed > 1000) break;
    fuzz::Choices choices(seed);
    fuzz::Injected what;
    std::string error;
    try {
      if (fuzz::import_with_injected_constants(choices, &what, &error)) ++imported;
      else ++refused;
    } catch (const std::exception& e) {
      std::string nodes;
      for (const std::string& n : what.nodes) nodes += "\n  " + n;
      FAIL() << "seed " << seed << ": " << e.what() << " escaped; the injected nodes:" << nodes;
    }
    if (error.find("overflows") != std::string::npos || error.find("not an int64 value") != std::string::npos) ++overflow;
  }
  std::printf("constant subgraphs: %d imported, %d refused (%d for an overflow or a float out of range)\n", imported,
              refused, overflow);
  // The generator reaches both outcomes and the overflow checks.
  EXPECT_GT(imported, 10);
  EXPECT_GT(refused, 10);
  EXPECT_GT(overflow, 0);
}

}  // namespace
}  // namespace glider
