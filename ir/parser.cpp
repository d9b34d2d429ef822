#include "ir/parser.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>

#include "ir/ops.h"
#include "ir/support.h"
#include "ir/verifier.h"

namespace glider::ir {

namespace {

enum class Tok { Name, Number, String, Punct, End };

struct Token {
  Tok kind = Tok::End;
  std::string text;
};

bool is_name_char(char c) {
  const auto u = static_cast<unsigned char>(c);
  return std::isalnum(u) || c == '_' || c == '.' || c == '-';
}

// Tokens of one line. Names may hold '.' and '-'; numbers start with a digit or a sign.
class Lexer {
 public:
  Lexer(std::string_view line, const std::string& where) : line_(line), where_(where) {}

  Token next() {
    while (pos_ < line_.size() && std::isspace(static_cast<unsigned char>(line_[pos_]))) ++pos_;
    if (pos_ >= line_.size() || line_[pos_] == '#') return {Tok::End, ""};
    const char c = line_[pos_];
    const size_t start = pos_;
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      while (pos_ < line_.size() && is_name_char(line_[pos_])) ++pos_;
      return {Tok::Name, std::string(line_.substr(start, pos_ - start))};
    }
    const bool signed_number = (c == '-' || c == '+') && pos_ + 1 < line_.size() &&
                               (std::isdigit(static_cast<unsigned char>(line_[pos_ + 1])) || line_[pos_ + 1] == '.');
    if (std::isdigit(static_cast<unsigned char>(c)) || signed_number) {
      ++pos_;
      while (pos_ < line_.size()) {
        const char d = line_[pos_];
        const bool exp_sign = (d == '-' || d == '+') && (line_[pos_ - 1] == 'e' || line_[pos_ - 1] == 'E');
        if (!(std::isdigit(static_cast<unsigned char>(d)) || d == '.' || d == 'e' || d == 'E' || exp_sign)) break;
        ++pos_;
      }
      return {Tok::Number, std::string(line_.substr(start, pos_ - start))};
    }
    if (c == '"') return {Tok::String, read_string()};
    ++pos_;
    return {Tok::Punct, std::string(1, c)};
  }

 private:
  std::string read_string() {
    std::string out;
    ++pos_;
    while (true) {
      if (pos_ >= line_.size()) user_error(where_ + ": unterminated string");
      const char c = line_[pos_++];
      if (c == '"') return out;
      if (c != '\\') {
        out += c;
        continue;
      }
      if (pos_ >= line_.size()) user_error(where_ + ": unterminated escape in string");
      const char e = line_[pos_++];
      if (e == '"' || e == '\\') {
        out += e;
      } else if (e == 'x' && pos_ + 2 <= line_.size()) {
        unsigned value = 0;
        const auto res = std::from_chars(line_.data() + pos_, line_.data() + pos_ + 2, value, 16);
        if (res.ptr != line_.data() + pos_ + 2) user_error(where_ + ": bad \\x escape in string");
        out += static_cast<char>(value);
        pos_ += 2;
      } else {
        user_error(where_ + ": unknown escape \\" + std::string(1, e) + " in string");
      }
    }
  }

  std::string_view line_;
  std::string where_;
  size_t pos_ = 0;
};

class LineParser {
 public:
  LineParser(std::string_view line, std::string where) : lex_(line, where), where_(std::move(where)) { advance(); }

  const Token& peek() const { return tok_; }
  bool at_end() const { return tok_.kind == Tok::End; }

  [[noreturn]] void fail(const std::string& expected) const {
    const std::string found = tok_.kind == Tok::End ? std::string("end of line") : quote(tok_.text);
    user_error(where_ + ": expected " + expected + ", found " + found);
  }

  std::string take(Tok kind, const char* what) {
    if (tok_.kind != kind) fail(what);
    std::string s = tok_.text;
    advance();
    return s;
  }
  void punct(char c) {
    if (tok_.kind != Tok::Punct || tok_.text[0] != c) fail(std::string("'") + c + "'");
    advance();
  }
  bool maybe_punct(char c) {
    if (tok_.kind == Tok::Punct && tok_.text[0] == c) {
      advance();
      return true;
    }
    return false;
  }
  void end() {
    if (!at_end()) fail("end of line");
  }

  int64_t integer() {
    const std::string s = take(Tok::Number, "an integer");
    int64_t v = 0;
    const auto res = std::from_chars(s.data(), s.data() + s.size(), v);
    if (res.ec != std::errc() || res.ptr != s.data() + s.size()) user_error(where_ + ": " + quote(s) + " is not an integer");
    return v;
  }
  float real() {
    const std::string s = take(Tok::Number, "a number");
    float v = 0;
    const char* first = s.data() + (s[0] == '+' ? 1 : 0);
    const auto res = std::from_chars(first, s.data() + s.size(), v);
    if (res.ec != std::errc() || res.ptr != s.data() + s.size() || !std::isfinite(v)) {
      user_error(where_ + ": " + quote(s) + " is not a finite float");
    }
    return v;
  }

  // dtype[d0,d1,...] with '?' for a dynamic dimension
  std::pair<DType, Shape> type() {
    const std::string name = take(Tok::Name, "a dtype (f32, i32, i8, u8)");
    const auto dtype = parse_dtype(name);
    if (!dtype) user_error(where_ + ": unknown dtype " + quote(name) + " (use f32, i32, i8 or u8)");
    Shape shape;
    punct('[');
    if (!maybe_punct(']')) {
      do {
        if (maybe_punct('?')) {
          shape.push_back(kDynamic);
        } else {
          shape.push_back(integer());
        }
      } while (maybe_punct(','));
      punct(']');
    }
    return {*dtype, shape};
  }

  // quant(scale=F, zp=I[, multiplier=[...], shift=[...]]); the dtype is the value's.
  bool maybe_quant(DType dtype, std::optional<QuantInfo>* out) {
    if (!(tok_.kind == Tok::Name && tok_.text == "quant")) return false;
    advance();
    QuantInfo q;
    q.dtype = dtype;
    punct('(');
    expect_key("scale");
    q.scale = real();
    punct(',');
    expect_key("zp");
    q.zero_point = int32();
    if (maybe_punct(',')) {
      expect_key("multiplier");
      q.multiplier = int32_list();
      punct(',');
      expect_key("shift");
      q.shift = int32_list();
    }
    punct(')');
    *out = q;
    return true;
  }
  void expect_key(const char* key) {
    const std::string k = take(Tok::Name, key);
    if (k != key) user_error(where_ + ": expected " + key + "=, found " + quote(k));
    punct('=');
  }
  int32_t int32() {
    const int64_t v = integer();
    if (v < INT32_MIN || v > INT32_MAX) user_error(where_ + ": " + std::to_string(v) + " does not fit int32");
    return static_cast<int32_t>(v);
  }
  std::vector<int32_t> int32_list() {
    std::vector<int32_t> out;
    punct('[');
    if (maybe_punct(']')) return out;
    do {
      if (out.size() >= (size_t{1} << 20)) user_error(where_ + ": list longer than 2^20 values");
      out.push_back(int32());
    } while (maybe_punct(','));
    punct(']');
    return out;
  }

  const std::string& where() const { return where_; }

 private:
  void advance() { tok_ = lex_.next(); }

  Lexer lex_;
  std::string where_;
  Token tok_;
};

void parse_constant(LineParser& p, Graph& graph) {
  const std::string name = p.take(Tok::Name, "a constant name");
  p.punct(':');
  auto [dtype, shape] = p.type();
  std::vector<float> scales;
  if (p.peek().kind == Tok::Name && p.peek().text == "scales") {
    p.take(Tok::Name, "scales");
    p.punct('=');
    p.punct('[');
    do {
      if (scales.size() >= (size_t{1} << 20)) user_error(p.where() + ": scales list longer than 2^20 values");
      scales.push_back(p.real());
    } while (p.maybe_punct(','));
    p.punct(']');
  }
  p.punct('=');
  for (int64_t d : shape) {
    if (d < 0 || d > (int64_t{1} << 31)) user_error(p.where() + ": constant " + quote(name) + " needs a static shape");
  }
  Tensor t;
  t.dtype = dtype;
  t.shape = shape;
  t.scales = std::move(scales);
  if (p.peek().kind == Tok::Name && p.peek().text == "elided") {
    p.take(Tok::Name, "elided");
    p.take(Tok::String, "the content hash string");
    t.elided = true;
  } else {
    // Counting before allocating: the element count is checked against the listed values.
    int64_t limit = 1;
    for (int64_t d : shape) limit = d == 0 ? 0 : std::min<int64_t>(limit * d, int64_t{1} << 31);
    p.punct('[');
    int64_t count = 0;
    if (!p.maybe_punct(']')) {
      do {
        if (++count > limit) user_error(p.where() + ": constant " + quote(name) + " lists more values than " + shape_str(shape) + " holds");
        if (dtype == DType::F32) {
          t.f32.push_back(p.real());
        } else {
          const int64_t v = p.integer();
          const bool fits = dtype == DType::I32 ? (v >= INT32_MIN && v <= INT32_MAX)
                            : dtype == DType::I8 ? (v >= -128 && v <= 127)
                                                 : (v >= 0 && v <= 255);
          if (!fits) user_error(p.where() + ": value " + std::to_string(v) + " does not fit " + dtype_name(dtype));
          if (dtype == DType::I32) t.i32.push_back(static_cast<int32_t>(v));
          if (dtype == DType::I8) t.i8.push_back(static_cast<int8_t>(v));
          if (dtype == DType::U8) t.u8.push_back(static_cast<uint8_t>(v));
        }
      } while (p.maybe_punct(','));
      p.punct(']');
    }
    if (count != limit) {
      user_error(p.where() + ": constant " + quote(name) + " lists " + std::to_string(count) + " values but " +
                 shape_str(shape) + " holds " + std::to_string(limit));
    }
  }
  p.end();
  if (!graph.constants.emplace(name, std::move(t)).second) {
    user_error(p.where() + ": constant " + quote(name) + " is defined twice");
  }
}

void parse_node(LineParser& p, Graph& graph, std::string name, std::vector<std::pair<DType, Shape>>& declared) {
  p.punct('=');
  const std::string op = p.take(Tok::Name, "an op name");
  const auto kind = parse_op(op);
  if (!kind) user_error(p.where() + ": unknown op " + quote(op));
  Node node;
  node.name = std::move(name);
  node.op = *kind;
  p.punct('(');
  if (!p.maybe_punct(')')) {
    do {
      node.inputs.push_back(p.take(Tok::Name, "an input name"));
    } while (p.maybe_punct(','));
    p.punct(')');
  }
  if (p.maybe_punct('{')) {
    do {
      const std::string key = p.take(Tok::Name, "an attribute name");
      p.punct('=');
      p.punct('[');
      std::vector<int64_t> values;
      if (!p.maybe_punct(']')) {
        do {
          values.push_back(p.integer());
        } while (p.maybe_punct(','));
        p.punct(']');
      }
      node.attrs[key] = std::move(values);
    } while (p.maybe_punct(','));
    p.punct('}');
  }
  p.punct(':');
  declared.push_back(p.type());
  p.maybe_quant(declared.back().first, &node.quant);
  p.end();
  graph.nodes.push_back(std::move(node));
}

}  // namespace

Graph parse_graph(std::string_view text, const std::string& source) {
  Graph graph;
  bool have_header = false;
  std::vector<std::pair<DType, Shape>> declared;
  std::vector<std::string> declared_where;
  size_t line_no = 0;
  size_t pos = 0;
  while (pos <= text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    const std::string_view line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    LineParser p(line, source + ":" + std::to_string(line_no));
    if (p.at_end()) continue;
    const std::string head = p.take(Tok::Name, "a statement (graph, input, vocabulary, instruction, action, const, "
                                               "output or NAME = op(...))");
    if (!have_header && head != "graph") p.fail("'graph \"NAME\"' as the first statement");
    if (head == "graph" && p.peek().kind == Tok::String) {
      if (have_header) user_error(p.where() + ": a second 'graph' statement");
      graph.name = p.take(Tok::String, "the graph name");
      have_header = true;
      p.end();
    } else if (head == "input" && p.peek().kind == Tok::Name) {
      Input in;
      in.name = p.take(Tok::Name, "an input name");
      p.punct(':');
      std::tie(in.dtype, in.shape) = p.type();
      const std::string kind = p.take(Tok::Name, "an input kind (image, tokens, instruction_id, previous_action)");
      const auto k = parse_input_kind(kind);
      if (!k) user_error(p.where() + ": unknown input kind " + quote(kind));
      in.kind = *k;
      if (p.peek().kind == Tok::Name && p.peek().text == "scale") {
        p.take(Tok::Name, "scale");
        p.punct('=');
        in.scale = p.real();
      }
      if (p.peek().kind == Tok::Name && p.peek().text == "pad_id") {
        p.take(Tok::Name, "pad_id");
        p.punct('=');
        const int64_t pad = p.integer();
        if (pad < 0 || pad > INT32_MAX) user_error(p.where() + ": pad_id must be in 0..2^31-1");
        in.pad_id = static_cast<int32_t>(pad);
      }
      p.maybe_quant(in.dtype, &in.quant);
      p.end();
      graph.inputs.push_back(std::move(in));
    } else if (head == "vocabulary" && p.peek().kind != Tok::Punct) {
      while (!p.at_end()) graph.vocabulary.push_back(p.take(Tok::String, "a quoted word"));
    } else if (head == "instruction" && p.peek().kind == Tok::String) {
      graph.instructions.push_back(p.take(Tok::String, "a quoted instruction"));
      p.end();
    } else if (head == "action" && p.peek().kind == Tok::String) {
      graph.actions.push_back(p.take(Tok::String, "a quoted action name"));
      p.end();
    } else if (head == "const" && p.peek().kind == Tok::Name) {
      parse_constant(p, graph);
    } else if (head == "output" && p.peek().kind == Tok::Name) {
      Output out;
      out.name = p.take(Tok::Name, "an output name");
      out.role = p.take(Tok::Name, "an output role (action_logits, value)");
      p.end();
      graph.outputs.push_back(std::move(out));
    } else {
      declared_where.push_back(p.where());
      parse_node(p, graph, head, declared);
    }
  }
  if (!have_header) user_error(source + ": empty IR text (expected 'graph \"NAME\"')");
  infer_types(graph);
  for (size_t i = 0; i < graph.nodes.size(); ++i) {
    const Node& node = graph.nodes[i];
    if (node.dtype != declared[i].first || node.shape != declared[i].second) {
      user_error(declared_where[i] + ": node " + quote(node.name) + " is declared " + dtype_name(declared[i].first) +
                 shape_str(declared[i].second) + " but its inputs give " + dtype_name(node.dtype) +
                 shape_str(node.shape));
    }
  }
  return graph;
}

}  // namespace glider::ir
