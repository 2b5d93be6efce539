#include "models/thread_pool.h"

namespace morphd::models {

ChunkPool::ChunkPool(int threads) {
  for (int i = 1; i < threads; ++i) pool_.emplace_back([this, i] { Worker(i); });
}

ChunkPool::~ChunkPool() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_go_.notify_all();
  for (auto& t : pool_) t.join();
}

void ChunkPool::Worker(int i) {
  uint64_t seen = 0;
  for (;;) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_go_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    const ChunkFn fn = job_fn_;
    void* ctx = job_ctx_;
    const int chunks = job_chunks_;
    lock.unlock();
    if (i < chunks) fn(ctx, i);
    lock.lock();
    if (--pending_ == 0) cv_done_.notify_one();
  }
}

void ChunkPool::Run(ChunkFn fn, void* ctx, int chunks) {
  if (chunks <= 1 || pool_.empty()) {
    fn(ctx, 0);
    return;
  }
  {
    // Every helper wakes and takes chunk i (nothing when i >= chunks).
    std::lock_guard<std::mutex> lock(mu_);
    job_fn_ = fn;
    job_ctx_ = ctx;
    job_chunks_ = chunks;
    pending_ = static_cast<int>(pool_.size());
    ++generation_;
  }
  cv_go_.notify_all();
  fn(ctx, 0);
  std::unique_lock<std::mutex> lock(mu_);
  cv_done_.wait(lock, [&] { return pending_ == 0; });
}

}  // namespace morphd::models
