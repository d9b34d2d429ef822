#include "frontend/native/safetensors.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "ir/support.h"

namespace glider::frontend {

namespace {

using ir::DType;
using ir::Tensor;

const char* st_dtype_name(DType d) {
  switch (d) {
    case DType::F32: return "F32";
    case DType::I32: return "I32";
    case DType::I8: return "I8";
    case DType::U8: return "U8";
  }
  return "?";
}

std::optional<DType> st_dtype(const std::string& name) {
  if (name == "F32") return DType::F32;
  if (name == "I32") return DType::I32;
  if (name == "I8") return DType::I8;
  if (name == "U8") return DType::U8;
  return std::nullopt;
}

uint64_t read_le64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

template <typename T>
std::vector<T> copy_le(const uint8_t* p, size_t n) {
  // Every platform glider targets (x86-64, RV32, GAP8) is little-endian, like the file.
  std::vector<T> out(n);
  if (n) std::memcpy(out.data(), p, n * sizeof(T));
  return out;
}

}  // namespace

Safetensors parse_safetensors(const std::vector<uint8_t>& bytes, const std::string& source) {
  auto fail = [&](const std::string& what) -> void { user_error(source + ": " + what); };
  if (bytes.size() < 8) fail("truncated: " + std::to_string(bytes.size()) + " bytes, shorter than the 8-byte header length");
  const uint64_t header_len = read_le64(bytes.data());
  if (header_len > bytes.size() - 8) {
    fail("header length " + std::to_string(header_len) + " runs past the end of the " + std::to_string(bytes.size()) +
         "-byte file (the file is truncated or not a safetensors file)");
  }
  if (header_len > kMaxSafetensorsHeaderBytes) {
    fail("header length " + std::to_string(header_len) + " is above the limit of " +
         std::to_string(kMaxSafetensorsHeaderBytes) + " bytes");
  }
  const uint8_t* data = bytes.data() + 8 + header_len;
  const uint64_t data_len = bytes.size() - 8 - header_len;

  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes.begin() + 8, bytes.begin() + 8 + static_cast<std::ptrdiff_t>(header_len));
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) fail("header must be a JSON object mapping tensor names to {dtype, shape, data_offsets}");

  Safetensors out;
  struct Span {
    uint64_t begin, end;
    std::string name;
  };
  std::vector<Span> spans;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& entry = it.value();
    if (name == "__metadata__") {
      if (!entry.is_object()) fail("__metadata__ must be an object of strings");
      for (auto m = entry.begin(); m != entry.end(); ++m) {
        if (!m.value().is_string()) fail("__metadata__ value " + quote(m.key()) + " must be a string");
        out.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const std::string where = "tensor " + quote(name);
    if (!entry.is_object() || !entry.contains("dtype") || !entry.contains("shape") || !entry.contains("data_offsets")) {
      fail(where + ": needs \"dtype\", \"shape\" and \"data_offsets\"");
    }
    if (!entry["dtype"].is_string()) fail(where + ": dtype must be a string");
    const std::string dtype_text = entry["dtype"].get<std::string>();
    const auto dtype = st_dtype(dtype_text);
    if (!dtype) {
      fail(where + ": dtype " + quote(dtype_text) + " is not supported (glider reads F32, I32, I8 and U8; convert the "
           "weights to float32 before exporting)");
    }
    const nlohmann::json& shape_json = entry["shape"];
    if (!shape_json.is_array() || shape_json.size() > 8) fail(where + ": shape must be an array of at most 8 dimensions");
    ir::Shape shape;
    uint64_t count = 1;
    for (const nlohmann::json& d : shape_json) {
      if (!d.is_number_integer() || (!d.is_number_unsigned() && d.get<int64_t>() < 0)) {
        fail(where + ": shape " + shape_json.dump() + " has a negative or non-integer dimension");
      }

      const uint64_t dim = d.get<uint64_t>();
      // Each dimension on its own too: beside a 0 the product stays 0, and a dimension of
      // 2^63 or more would turn negative as an int64.
      if (dim > (uint64_t{1} << 31) || (dim != 0 && count > (uint64_t{1} << 31) / dim)) {
        fail(where + ": shape " + shape_json.dump() + " has more than 2^31 elements (overflowing dimensions)");
      }
      count *= dim;
      shape.push_back(static_cast<int64_t>(dim));
    }
    const nlohmann::json& offsets = entry["data_offsets"];
    if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() ||
        !offsets[1].is_number_unsigned()) {
      fail(where + ": data_offsets must be [begin, end], two non-negative integers");
    }
    const uint64_t begin = offsets[0].get<uint64_t>(), end = offsets[1].get<uint64_t>();
    if (begin > end || end > data_len) {
      fail(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
           "] lie outside the data section of " + std::to_string(data_len) + " bytes (the file is truncated or corrupt)");
    }
    const uint64_t want = count * ir::dtype_size(*dtype);
    if (end - begin != want) {
      fail(where + ": holds " + std::to_string(end - begin) + " bytes but " + dtype_text + shape_json.dump() + " needs " +
           std::to_string(want));
    }
    spans.push_back({begin, end, name});

    Tensor t;
    t.dtype = *dtype;
    t.shape = shape;
    const uint8_t* p = data + begin;
    switch (*dtype) {
      case DType::F32: t.f32 = copy_le<float>(p, count); break;
      case DType::I32: t.i32 = copy_le<int32_t>(p, count); break;
      case DType::I8: t.i8 = copy_le<int8_t>(p, count); break;
      case DType::U8: t.u8 = copy_le<uint8_t>(p, count); break;
    }
    for (size_t i = 0; i < t.f32.size(); ++i) {
      if (!std::isfinite(t.f32[i])) {
        fail(where + ": element " + std::to_string(i) + " is " + (std::isnan(t.f32[i]) ? "NaN" : "infinite") +
             " (the weights are corrupt or training diverged)");
      }
    }
    out.tensors.emplace(name, std::move(t));
  }
  std::sort(spans.begin(), spans.end(), [](const Span& a, const Span& b) { return a.begin < b.begin; });
  for (size_t i = 1; i < spans.size(); ++i) {
    if (spans[i].begin < spans[i - 1].end) {
      fail("tensors " + quote(spans[i - 1].name) + " and " + quote(spans[i].name) + " overlap in the data section");
    }
  }
  return out;
}

Safetensors read_safetensors(const std::string& path) {
  return parse_safetensors(read_file(path, kMaxSafetensorsFileBytes), path);
}

std::string encode_safetensors(const Safetensors& file) {
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!file.metadata.empty()) {
    nlohmann::ordered_json meta = nlohmann::ordered_json::object();
    for (const auto& [k, v] : file.metadata) meta[k] = v;
    header["__metadata__"] = meta;
  }
  uint64_t offset = 0;
  for (const auto& [name, t] : file.tensors) {
    GLIDER_INTERNAL_CHECK(!t.elided, "encode_safetensors: tensor " + name + " has no data");
    const uint64_t size = t.byte_size();
    header[name] = {{"dtype", st_dtype_name(t.dtype)}, {"shape", t.shape}, {"data_offsets", {offset, offset + size}}};
    offset += size;
  }
  std::string head = header.dump();
  head.append((8 - head.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  uint64_t len = head.size();
  for (int i = 0; i < 8; ++i) out[static_cast<size_t>(i)] = static_cast<char>((len >> (8 * i)) & 0xff);
  out += head;
  out.reserve(out.size() + offset);
  for (const auto& [name, t] : file.tensors) out.append(static_cast<const char*>(t.raw()), t.byte_size());
  return out;
}

void write_safetensors(const std::string& path, const Safetensors& file) {
  write_file_atomic(path, encode_safetensors(file));
}

}  // namespace glider::frontend
