// Data-parallel training across processes: a thin layer over torch.distributed's C++ core
// (c10d) as Debian's libtorch ships it: a TCPStore for the rendezvous and ProcessGroupGloo
// for the collectives (CPU tensors over TCP). PPO (ppo.cpp) uses it to sum gradients and
// statistics across ranks, to broadcast the checkpoint it resumes from and to gather the
// environments' positions for the checkpoint rank 0 writes. docs/distributed-training.md.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace glider::rl {

// True when this build has the gloo backend (libgloo-dev's headers were found).
bool distributed_available();

class ProcessGroup {
 public:
  // Joins a group of world_size processes. store is HOST:PORT of the rendezvous (a
  // TCPStore that rank 0 serves and the others connect to); rank 0 waits up to
  // timeout_seconds for the others. Throws std::invalid_argument on a bad address or
  // rank, std::runtime_error when the group cannot be formed.
  static std::unique_ptr<ProcessGroup> connect(const std::string& store, int rank, int world_size,
                                               int timeout_seconds = 300);
  virtual ~ProcessGroup() = default;

  virtual int rank() const = 0;
  virtual int size() const = 0;
  // In place: every rank ends with the element-wise sum over the ranks (bit-identical on
  // every rank; the order of the additions is gloo's, see the docs).
  virtual void all_reduce_sum(torch::Tensor& t) = 0;
  // A collective started and not yet finished; wait() finishes it (and rethrows its error).
  class Pending {
   public:
    virtual ~Pending() = default;
    virtual void wait() = 0;
  };
  // all_reduce_sum started on the group's own thread; returns at once. t must not be touched
  // until wait() returns. Collectives run in the order they are started, which must be the
  // same on every rank.
  virtual std::unique_ptr<Pending> all_reduce_sum_start(torch::Tensor& t) = 0;
  // In place: every rank ends with root's tensor (same shape and dtype on all ranks).
  virtual void broadcast(torch::Tensor& t, int root = 0) = 0;
  // Every rank ends with root's bytes.
  std::string broadcast_bytes(const std::string& bytes, int root = 0);
  // Every rank ends with every rank's bytes, in rank order.
  virtual std::vector<std::string> all_gather_bytes(const std::string& bytes) = 0;
};

// Sums the parameters' gradients over the ranks while backward is still running, as
// torch's DistributedDataParallel does: the parameters are grouped into buckets in reverse
// order (roughly the order in which backward produces their gradients); a hook on every
// parameter copies its gradient into its bucket, and a bucket's all-reduce starts as soon
// as all of its gradients are in and every earlier bucket has started, so that the
// transfer of FC1's gradient (97% of the bytes of the paper's CNN at 129x97) overlaps the
// convolutions' backward. Buckets start in bucket order on every rank, whatever its
// backward did: a rank with no samples in a minibatch (no backward) starts them all in
// finish(), with zeros. Each bucket carries one flag per parameter, so that a gradient is
// defined after finish() exactly when it was defined on some rank.
class GradientSum {
 public:
  // params must outlive this object (the hooks are removed in the destructor).
  GradientSum(ProcessGroup& group, std::vector<torch::Tensor> params, int64_t bucket_floats = int64_t{1} << 20);
  ~GradientSum();
  GradientSum(const GradientSum&) = delete;
  GradientSum& operator=(const GradientSum&) = delete;

  // Before backward, instead of the optimiser's zero_grad: clears the gradients and arms
  // the hooks for one backward pass.
  void begin();
  // After backward, or instead of it: starts the buckets that have not started, then the
  // all-reduce of also (when defined: e.g. statistics, summed in the same round), waits for
  // all of them and writes the sums into the parameters' .grad.
  void finish(torch::Tensor* also = nullptr);
  // Seconds finish() spent waiting since the last call (what the overlap did not hide).
  double take_wait_seconds();

 private:
  struct Bucket {
    std::vector<int> params;  // indices into params_
    std::vector<int64_t> offset;  // of each parameter's gradient in flat
    torch::Tensor flat;       // gradients, then one defined-flag per parameter
    int pending = 0;          // gradients still to arrive in this pass
    std::unique_ptr<ProcessGroup::Pending> work;
  };
  void arrived(int param, const torch::Tensor& grad);
  void start_ready();  // starts buckets in order while the next one is complete

  ProcessGroup& group_;
  std::vector<torch::Tensor> params_;
  std::vector<int> bucket_of_, slot_of_;
  std::vector<Bucket> buckets_;
  std::vector<unsigned> hooks_;
  bool armed_ = false;
  size_t next_start_ = 0;  // the first bucket not started in this pass
  double wait_seconds_ = 0;
};

// Ranks on one machine (a loopback store) each get a CPU of their own, when there are
// enough: rank r is pinned to the r-th CPU of the process's affinity mask, so that the
// scheduler never runs two ranks' compute threads on one core while another core idles
// (each rank's gloo thread then shares its rank's core). Measured on 2 cores at 129x97:
// 2 ranks at 560-569 steps/s pinned, 542-549 not (docs/distributed-training.md).
// GLIDER_RL_PIN=0 turns it off. Returns the CPU pinned to, or -1 when not pinned.
int pin_rank_to_cpu(const std::string& store, int rank, int world_size);

// "HOST:PORT" -> host and port; throws std::invalid_argument with the option's name.
void parse_store_address(const std::string& address, std::string& host, int& port);

}  // namespace glider::rl
