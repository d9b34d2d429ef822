#include "passes/pipeline.h"

#include <chrono>
#include <functional>
#include <ostream>

#include "ir/support.h"
#include "ir/verifier.h"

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
    return n;
  }();
  return names;
}

ir::Graph run_pipeline(const ir::Graph& input, const PipelineOptions& options, std::vector<PassRecord>* records) {
  for (const std::string& name : options.print_after) {
    bool known = false;
    for (const std::string& p : pass_names()) known = known || p == name;
    if (!known) {
      std::string all;
      for (const std::string& p : pass_names()) all += (all.empty() ? "" : ", ") + p;
      user_error("--print-after: unknown pass " + quote(name) + "; the passes are " + all);
    }
  }
  ir::Graph graph = input;
  for (const Pass& pass : passes()) {
    PassRecord rec;
    rec.name = pass.name;
    const auto start = std::chrono::steady_clock::now();
    ir::Graph next = pass.run(graph, options, &rec.why_not);
    rec.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    rec.changed = rec.why_not.empty();
    try {
      ir::verify(next);
    } catch (const UserError& e) {
      GLIDER_INTERNAL_CHECK(false, std::string("pass ") + pass.name + " produced an invalid graph: " + e.what());
    }
    if (options.log) {
      std::ostream& log = *options.log;
      if (!rec.changed) log << "; " << pass.name << ": not applied: " << rec.why_not << "\n";
      if (rec.changed && (options.print_after_all || options.print_after.count(pass.name))) {
        log << "; ---- IR after " << pass.name << " ----\n" << ir::print_graph(next, options.print);
      }
      if (options.time_passes) log << "; " << pass.name << ": " << rec.milliseconds << " ms\n";
    }
    graph = std::move(next);
    if (records) records->push_back(rec);
  }
  return graph;
}

}  // namespace glider::passes
