#include "passes/pipeline.h"

#include <chrono>
#include <functional>
#include <ostream>

#include "ir/support.h"
#include "ir/verifier.h"
#include "passes/lower.h"

namespace glider::passes {

namespace {

using PassFn = std::function<ir::Graph(const ir::Graph&, const PipelineOptions&, std::string*)>;

struct Pass {
  const char* name;
  PassFn run;
};

const std::vector<Pass>& passes() {
  static const std::vector<Pass> list = {
      {"prune_outputs", [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return prune_outputs(g, o.prune, w); }},
      {"gru_to_vector_map",
       [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return gru_to_vector_map(g, o.vector_map, w); }},
      {"fold_vector_map_into_fc",
       [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return fold_vector_map_into_fc(g, o.fold, w); }},
      {"fuse", [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return fuse(g, o.fuse, w); }},
      {"sparsify", [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return sparsify(g, o.sparsify, w); }},
      {"quantize", [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return quantize(g, o.quantize, w); }},
      {"tile", [](const ir::Graph& g, const PipelineOptions& o, std::string* w) { return tile(g, o.tile, w); }},
  };
  return list;
}

}  // namespace

const std::vector<std::string>& pass_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const Pass& p : passes()) n.push_back(p.name);
    n.push_back("lower");  // graph -> lowered IR, after every graph pass
    return n;
  }();
  return names;
}

namespace {

void check_known(const std::string& name, const char* option) {
  for (const std::string& p : pass_names()) {
    if (p == name) return;
  }
  std::string all;
  for (const std::string& p : pass_names()) all += (all.empty() ? "" : ", ") + p;
  user_error(std::string(option) + ": unknown pass " + quote(name) + "; the passes are " + all);
}

// lower: the tiled graph to the lowered IR that the cost model, backends and simulator read.
void run_lower(const ir::Graph& graph, const PipelineOptions& options, PassRecord& rec) {
  if (!options.tile.target) {
    rec.why_not = "no target description (--target-desc)";
    return;
  }
  LoweredGraph lowered = lower(graph, *options.tile.target);
  if (options.log && (options.print_after_all || options.print_after.count("lower"))) {
    *options.log << "; ---- lowered IR after lower ----\n" << print_lowered(lowered);
  }
  if (options.lowered) *options.lowered = std::move(lowered);
}

}  // namespace

ir::Graph run_passes(const ir::Graph& input, const std::vector<std::string>& names, const PipelineOptions& options,
                     std::vector<PassRecord>* records) {
  for (const std::string& name : options.print_after) check_known(name, "--print-after");
  for (const std::string& name : names) check_known(name, "--passes");
  ir::Graph graph = input;
  for (const std::string& name : names) {
    PassRecord rec;
    rec.name = name;
    const auto start = std::chrono::steady_clock::now();
    if (name == "lower") {
      run_lower(graph, options, rec);
      rec.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      rec.changed = rec.why_not.empty();
    } else {
      const Pass* pass = nullptr;
      for (const Pass& p : passes()) {
        if (name == p.name) pass = &p;
      }
      ir::Graph next = pass->run(graph, options, &rec.why_not);
      rec.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      rec.changed = rec.why_not.empty();
      try {
        ir::verify(next);
      } catch (const UserError& e) {
        GLIDER_INTERNAL_CHECK(false, "pass " + name + " produced an invalid graph: " + e.what());
      }
      if (options.log && rec.changed && (options.print_after_all || options.print_after.count(name))) {
        *options.log << "; ---- IR after " << name << " ----\n" << ir::print_graph(next, options.print);
      }
      graph = std::move(next);
    }
    if (options.log) {
      if (!rec.changed) *options.log << "; " << name << ": not applied: " << rec.why_not << "\n";
      if (options.time_passes) *options.log << "; " << name << ": " << rec.milliseconds << " ms\n";
    }
    if (records) records->push_back(rec);
  }
  return graph;
}

ir::Graph run_pipeline(const ir::Graph& input, const PipelineOptions& options, std::vector<PassRecord>* records) {
  return run_passes(input, pass_names(), options, records);
}

}  // namespace glider::passes
