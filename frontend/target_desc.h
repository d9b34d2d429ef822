// Reads and validates a target description (targets/gap8.json is the reference). Every
// number is {"value": ..., "source": "..."}; a missing field, a missing source, a zero,
// negative or absurd value is a UserError naming the file and the field.
#pragma once

#include <string>

#include "ir/target.h"

namespace glider::frontend {

ir::Target read_target(const std::string& path);
ir::Target parse_target(const std::string& json_text, const std::string& source);

}  // namespace glider::frontend
