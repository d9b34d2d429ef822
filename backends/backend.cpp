#include "backends/backend.h"

#include <filesystem>
#include <nlohmann/json.hpp>

#include "backends/gap8/gap8_backend.h"
#include "backends/x86/x86_backend.h"
#include "ir/support.h"

namespace glider::backends {

const std::vector<Backend>& all_backends() {
  static const std::vector<Backend> list = {
      {"x86", "portable C99 for a host CPU (float or int8)", kFloat | kInt8, false, true, x86::unsupported,
       x86::runtime_files, x86::emit, {{"x86", RunMode::Host, "the host compiler"}}},
      {"gap8", "PMSIS-style tiled int8 C for the GAP8 cluster", kInt8, true, false, gap8::unsupported,
       gap8::runtime_files, gap8::emit,
       {{"gap8", RunMode::HostPmsis, "host build of the GAP8 code with glider's host PMSIS"},
        {"rv32", RunMode::Rv32Qemu, "the GAP8 code for 32-bit RISC-V under QEMU"},
        {"sim", RunMode::Simulator, "the GAP8 code with the simulator's accounting"}}},
  };
  return list;
}

std::string backend_list() {
  std::string known;
  for (const Backend& b : all_backends()) known += (known.empty() ? "" : ", ") + std::string(b.name);
  return known;
}

const Backend& find_backend(const std::string& name) {
  for (const Backend& b : all_backends()) {
    if (name == b.name) return b;
  }
  user_error("unknown target " + quote(name) + "; the targets are " + backend_list());
}

const Backend& default_backend() { return all_backends().front(); }

const Backend& native_backend() {
  for (const Backend& b : all_backends()) {
    if (b.native) return b;
  }
  internal_error(__FILE__, __LINE__, "no backend runs on this machine");
}

std::string golden_target_list() {
  std::string known;
  for (const Backend& b : all_backends()) {
    for (const GoldenRun& r : b.runs) {
      known += (known.empty() ? "" : ", ") + std::string(r.name) + " (" + r.description + ")";
    }
  }
  return known;
}

GoldenTarget find_golden_target(const std::string& name) {
  if (name.empty()) return {&default_backend(), &default_backend().runs.front()};
  for (const Backend& b : all_backends()) {
    for (const GoldenRun& r : b.runs) {
      if (name == r.name) return {&b, &r};
    }
  }
  user_error("golden: target " + quote(name) + " is not one of " + golden_target_list());
}

GoldenTarget golden_target_for(RunMode mode) {
  for (const Backend& b : all_backends()) {
    for (const GoldenRun& r : b.runs) {
      if (r.mode == mode) return {&b, &r};
    }
  }
  internal_error(__FILE__, __LINE__, "no backend runs in the requested mode");
}

namespace {
constexpr const char* kManifest = "glider_manifest.json";
}

void write_emitted(const EmitResult& result, const std::string& backend, const std::string& dir) {
  nlohmann::ordered_json m;
  m["format"] = "glider-emit";
  m["version"] = 1;
  m["backend"] = backend;
  m["l3_bytes"] = result.l3_bytes;
  m["external_weights"] = result.external_weights;
  m["entry_points"] = result.entry_points;
  m["logit_scale"] = result.logit_scale;
  nlohmann::ordered_json files = nlohmann::ordered_json::array();
  for (const EmittedFile& f : result.files) {
    write_file_atomic((std::filesystem::path(dir) / f.name).string(), f.contents);
    files.push_back(f.name);
  }
  m["files"] = files;
  write_file_atomic((std::filesystem::path(dir) / kManifest).string(), m.dump(2) + "\n");
}

EmitResult read_manifest(const std::string& dir, const std::string& backend) {
  const std::string path = (std::filesystem::path(dir) / kManifest).string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    user_error(path + " does not exist: " + dir + " holds no code emitted by glider compile (re-emit it)");
  }
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(read_text_file(path, 1 << 20));
  } catch (const nlohmann::json::exception& e) {
    user_error(path + ": not JSON (" + e.what() + "); re-emit the code with glider compile");
  }
  auto field = [&](const char* key) -> const nlohmann::json& {
    if (!m.is_object() || !m.contains(key)) user_error(path + ": missing field " + quote(key) + "; re-emit the code");
    return m[key];
  };
  if (!field("format").is_string() || field("format").get<std::string>() != "glider-emit" || !field("version").is_number_integer() ||
      field("version").get<int>() != 1) {
    user_error(path + ": not a glider-emit manifest of version 1; re-emit the code with this glider");
  }
  if (!field("backend").is_string() || field("backend").get<std::string>() != backend) {
    user_error(path + ": the code in " + dir + " was emitted for another backend than " + quote(backend) +
               "; re-emit it or choose that backend's golden target");
  }
  EmitResult r;
  if (!field("l3_bytes").is_number_integer() || field("l3_bytes").get<int64_t>() < 0 ||
      field("l3_bytes").get<int64_t>() > (int64_t{1} << 32)) {
    user_error(path + ": l3_bytes must be an integer in 0..2^32");
  }
  r.l3_bytes = field("l3_bytes").get<int64_t>();
  if (!field("external_weights").is_string()) user_error(path + ": external_weights must be a string");
  r.external_weights = field("external_weights").get<std::string>();
  if (!field("entry_points").is_array()) user_error(path + ": entry_points must be an array");
  for (const auto& e : field("entry_points")) {
    if (!e.is_string()) user_error(path + ": entry_points must hold strings");
    r.entry_points.push_back(e.get<std::string>());
  }
  if (!field("logit_scale").is_number() || !(field("logit_scale").get<double>() >= 0)) {
    user_error(path + ": logit_scale must be a number >= 0");
  }
  r.logit_scale = field("logit_scale").get<double>();
  return r;
}

const char* glider_version() { return GLIDER_VERSION; }

}  // namespace glider::backends
