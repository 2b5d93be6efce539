// The Workspace's helper threads: ChunkPool(threads) starts threads - 1 helpers; Run(fn, ctx,
// chunks) calls fn(ctx, i) for i in 0..chunks-1, chunk 0 on the calling thread and chunk i on
// helper i (helpers with i >= chunks wake and do nothing), and returns when every helper is
// done. One caller at a time (the Workspace's owner). No allocation in Run.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace morphd::models {

class ChunkPool {
 public:
  using ChunkFn = void (*)(void* ctx, int chunk);

  explicit ChunkPool(int threads);
  ~ChunkPool();
  ChunkPool(const ChunkPool&) = delete;
  ChunkPool& operator=(const ChunkPool&) = delete;

  int threads() const { return static_cast<int>(pool_.size()) + 1; }
  // chunks in 1..threads(). chunks == 1 runs fn(ctx, 0) here and wakes no helper.
  void Run(ChunkFn fn, void* ctx, int chunks);

 private:
  void Worker(int i);

  std::vector<std::thread> pool_;
  std::mutex mu_;
  std::condition_variable cv_go_, cv_done_;
  uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
  ChunkFn job_fn_ = nullptr;
  void* job_ctx_ = nullptr;
  int job_chunks_ = 1;
};

}  // namespace morphd::models
