// The runtime's source files, embedded in the compiler at build time so that emitted
// programs are self-contained without the compiler knowing where it was installed.
#pragma once

#include <string_view>

namespace glider::runtime {

struct EmbeddedFile {
  const char* name;  // file name, e.g. "glider_f32.c"
  std::string_view contents;
};

// Null-terminated (name == nullptr) list of every runtime file.
extern const EmbeddedFile kEmbeddedFiles[];

// Contents of a runtime file by name; empty if there is none.
std::string_view embedded_file(std::string_view name);

}  // namespace glider::runtime
