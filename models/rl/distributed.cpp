#include "models/rl/distributed.h"

#include <sched.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#ifdef GLIDER_HAVE_GLOO
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#endif

namespace glider::rl {

void parse_store_address(const std::string& address, std::string& host, int& port) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size())
    throw std::invalid_argument("--store " + address + ": expected HOST:PORT, e.g. 127.0.0.1:29500");
  host = address.substr(0, colon);
  char* end = nullptr;
  const long p = std::strtol(address.c_str() + colon + 1, &end, 10);
  if (*end != '\0' || p < 1 || p > 65535) throw std::invalid_argument("--store " + address + ": port must be 1..65535");
  port = static_cast<int>(p);
}

namespace {
bool is_loopback(const std::string& host) { return host == "localhost" || host.rfind("127.", 0) == 0; }
}  // namespace

int pin_rank_to_cpu(const std::string& store, int rank, int world_size) {
  if (const char* e = std::getenv("GLIDER_RL_PIN"); e && std::string(e) == "0") return -1;
  std::string host;
  int port = 0;
  parse_store_address(store, host, port);
  if (!is_loopback(host)) return -1;  // ranks on several machines
  cpu_set_t mask;
  CPU_ZERO(&mask);
  if (sched_getaffinity(0, sizeof mask, &mask) != 0 || CPU_COUNT(&mask) < world_size) return -1;
  int seen = 0;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (!CPU_ISSET(cpu, &mask)) continue;
    if (seen++ != rank) continue;
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    return sched_setaffinity(0, sizeof one, &one) == 0 ? cpu : -1;
  }
  return -1;
}

std::string ProcessGroup::broadcast_bytes(const std::string& bytes, int root) {
  torch::Tensor n = torch::tensor({static_cast<int64_t>(bytes.size())}, torch::kInt64);
  broadcast(n, root);
  torch::Tensor buf = torch::zeros({std::max<int64_t>(1, n.item<int64_t>())}, torch::kUInt8);
  if (rank() == root) std::memcpy(buf.data_ptr<uint8_t>(), bytes.data(), bytes.size());
  broadcast(buf, root);
  return std::string(reinterpret_cast<const char*>(buf.data_ptr<uint8_t>()), static_cast<size_t>(n.item<int64_t>()));
}

GradientSum::GradientSum(ProcessGroup& group, std::vector<torch::Tensor> params, int64_t bucket_floats)
    : group_(group), params_(std::move(params)) {
  const int K = static_cast<int>(params_.size());
  bucket_of_.assign(K, -1);
  slot_of_.assign(K, -1);
  int64_t filled = 0;
  for (int i = K - 1; i >= 0; --i) {  // reverse registration order: the output layers first
    if (buckets_.empty() || filled >= bucket_floats) {
      buckets_.emplace_back();
      filled = 0;
    }
    Bucket& b = buckets_.back();
    bucket_of_[i] = static_cast<int>(buckets_.size()) - 1;
    slot_of_[i] = static_cast<int>(b.params.size());
    b.params.push_back(i);
    b.offset.push_back(filled);
    filled += params_[i].numel();
  }
  for (Bucket& b : buckets_) {
    int64_t n = 0;
    for (int i : b.params) n += params_[i].numel();
    b.flat = torch::zeros({n + static_cast<int64_t>(b.params.size())}, torch::kFloat32);
  }
  for (int i = 0; i < K; ++i)
    hooks_.push_back(params_[i].register_hook([this, i](torch::Tensor g) { arrived(i, g); }));
}

GradientSum::~GradientSum() {
  for (size_t i = 0; i < hooks_.size(); ++i) params_[i].remove_hook(hooks_[i]);
}

void GradientSum::begin() {
  for (Bucket& b : buckets_) {
    const int64_t total = b.flat.numel() - static_cast<int64_t>(b.params.size());
    b.flat.narrow(0, total, static_cast<int64_t>(b.params.size())).zero_();  // the flags
    b.pending = static_cast<int>(b.params.size());
    b.work.reset();
  }
  // The last pass's .grad are views of the buckets (see finish): undefined again, so that
  // backward gives each parameter a fresh gradient instead of adding into its bucket.
  for (torch::Tensor& p : params_) p.mutable_grad() = torch::Tensor();
  next_start_ = 0;
  armed_ = true;
}

void GradientSum::arrived(int param, const torch::Tensor& grad) {
  if (!armed_) return;  // a backward that is not a training step's
  Bucket& b = buckets_[bucket_of_[param]];
  const int s = slot_of_[param];
  const int64_t total = b.flat.numel() - static_cast<int64_t>(b.params.size());
  torch::NoGradGuard no_grad;
  b.flat.narrow(0, b.offset[s], grad.numel()).copy_(grad.reshape({-1}));
  float* flag = b.flat.data_ptr<float>() + total + s;
  if (*flag == 0.0f) {
    *flag = 1.0f;
    --b.pending;
  }
  start_ready();
}

void GradientSum::start_ready() {
  while (next_start_ < buckets_.size() && buckets_[next_start_].pending == 0) {
    Bucket& b = buckets_[next_start_++];
    b.work = group_.all_reduce_sum_start(b.flat);
  }
}

void GradientSum::finish(torch::Tensor* also) {
  armed_ = false;
  for (size_t k = next_start_; k < buckets_.size(); ++k) {  // a gradient that did not come is a zero with flag 0
    Bucket& b = buckets_[k];
    const int64_t total = b.flat.numel() - static_cast<int64_t>(b.params.size());
    const float* flags = b.flat.data_ptr<float>() + total;
    for (size_t s = 0; s < b.params.size(); ++s)
      if (flags[s] == 0.0f) b.flat.narrow(0, b.offset[s], params_[b.params[s]].numel()).zero_();
    b.pending = 0;
  }
  start_ready();
  std::unique_ptr<ProcessGroup::Pending> extra;
  if (also && also->defined()) extra = group_.all_reduce_sum_start(*also);
  const auto t0 = std::chrono::steady_clock::now();
  for (Bucket& b : buckets_) b.work->wait();
  if (extra) extra->wait();
  wait_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  torch::NoGradGuard no_grad;
  for (Bucket& b : buckets_) {
    const int64_t total = b.flat.numel() - static_cast<int64_t>(b.params.size());
    const float* flags = b.flat.data_ptr<float>() + total;
    for (size_t s = 0; s < b.params.size(); ++s) {
      torch::Tensor& p = params_[b.params[s]];
      // The sum in place: .grad becomes a view of the bucket (no copy), until begin().
      if (flags[s] > 0) p.mutable_grad() = b.flat.narrow(0, b.offset[s], p.numel()).view(p.sizes());
      else p.mutable_grad() = torch::Tensor();
    }
  }
}

double GradientSum::take_wait_seconds() {
  const double s = wait_seconds_;
  wait_seconds_ = 0;
  return s;
}

#ifdef GLIDER_HAVE_GLOO
namespace {

class GlooGroup final : public ProcessGroup {
 public:
  GlooGroup(c10::intrusive_ptr<c10d::Store> store, c10::intrusive_ptr<c10d::ProcessGroupGloo> pg)
      : store_(std::move(store)), pg_(std::move(pg)) {}
  int rank() const override { return pg_->getRank(); }
  int size() const override { return pg_->getSize(); }
  void all_reduce_sum(torch::Tensor& t) override {
    std::vector<torch::Tensor> ts{t};
    pg_->allreduce(ts)->wait();
  }
  std::unique_ptr<Pending> all_reduce_sum_start(torch::Tensor& t) override {
    struct Work final : Pending {
      c10::intrusive_ptr<c10d::Work> w;
      void wait() override { w->wait(); }
    };
    std::vector<torch::Tensor> ts{t};
    auto p = std::make_unique<Work>();
    p->w = pg_->allreduce(ts);
    return p;
  }
  void broadcast(torch::Tensor& t, int root) override {
    std::vector<torch::Tensor> ts{t};
    c10d::BroadcastOptions o;
    o.rootRank = root;
    pg_->broadcast(ts, o)->wait();
  }
  std::vector<std::string> all_gather_bytes(const std::string& bytes) override {
    // gloo gathers equal shapes: the lengths first, then every rank's bytes padded to the longest.
    torch::Tensor lengths = torch::zeros({size()}, torch::kInt64);
    lengths[rank()] = static_cast<int64_t>(bytes.size());
    all_reduce_sum(lengths);
    const int64_t longest = std::max<int64_t>(1, lengths.max().item<int64_t>());
    std::vector<torch::Tensor> in{torch::zeros({longest}, torch::kUInt8)};
    std::memcpy(in[0].data_ptr<uint8_t>(), bytes.data(), bytes.size());
    std::vector<std::vector<torch::Tensor>> out(1);
    for (int r = 0; r < size(); ++r) out[0].push_back(torch::empty({longest}, torch::kUInt8));
    pg_->allgather(out, in)->wait();
    std::vector<std::string> result;
    for (int r = 0; r < size(); ++r)
      result.emplace_back(reinterpret_cast<const char*>(out[0][r].data_ptr<uint8_t>()),
                          static_cast<size_t>(lengths[r].item<int64_t>()));
    return result;
  }

 private:
  c10::intrusive_ptr<c10d::Store> store_;  // kept alive: rank 0's serves the others
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg_;
};

}  // namespace

bool distributed_available() { return true; }

std::unique_ptr<ProcessGroup> ProcessGroup::connect(const std::string& address, int rank, int world_size,
                                                    int timeout_seconds) {
  if (world_size < 1 || world_size > 1024) throw std::invalid_argument("--world-size must be in 1..1024");
  if (rank < 0 || rank >= world_size)
    throw std::invalid_argument("--rank " + std::to_string(rank) + " must be in 0.." + std::to_string(world_size - 1));
  std::string host;
  int port = 0;
  parse_store_address(address, host, port);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(port);
    so.isServer = rank == 0;
    so.numWorkers = static_cast<size_t>(world_size);
    so.waitWorkers = true;
    so.timeout = std::chrono::seconds(timeout_seconds);
    auto store = c10::make_intrusive<c10d::TCPStore>(host, so);
    // Rank 0 may spend minutes writing a checkpoint while the others wait in the next
    // collective: a generous timeout.
    auto opts = c10d::ProcessGroupGloo::Options::create(std::chrono::minutes(30));
    // The address this process listens on for its peers: GLIDER_GLOO_IFACE names a network
    // interface; otherwise loopback for a loopback store, else what this host's name resolves to.
    if (const char* iface = std::getenv("GLIDER_GLOO_IFACE"); iface && *iface)
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(iface));
    else if (is_loopback(host))
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    opts->threads = 1;  // one collective at a time; training is single-threaded per process
    auto pg = c10::make_intrusive<c10d::ProcessGroupGloo>(store, rank, world_size, opts);
    return std::make_unique<GlooGroup>(store, pg);
  } catch (const c10::Error& e) {
    throw std::runtime_error("cannot form the process group at " + address + " (rank " + std::to_string(rank) + " of " +
                             std::to_string(world_size) + "): " + e.what_without_backtrace());
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot form the process group at " + address + " (rank " + std::to_string(rank) + " of " +
                             std::to_string(world_size) + "): " + e.what());
  }
}

#else

bool distributed_available() { return false; }

std::unique_ptr<ProcessGroup> ProcessGroup::connect(const std::string&, int, int, int) {
  throw std::invalid_argument("--world-size > 1 needs the gloo backend: this build found no gloo headers "
                              "(Debian libgloo-dev); install it and re-run cmake");
}

#endif

}  // namespace glider::rl
