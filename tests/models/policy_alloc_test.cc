// Counts heap allocations by replacing global operator new in this test binary: after the
// Workspace is built, BeginRow / StepRows / ShortenRow / ReadAction must not allocate.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "models/policy.h"
#include "tests/models/test_inputs.h"
#include "tests/support/log_checked_test.h"

namespace {
std::atomic<long> g_allocs{0};
}  // namespace

void* operator new(std::size_t n) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::aligned_alloc(static_cast<size_t>(a), (n + static_cast<size_t>(a) - 1) /
                                                              static_cast<size_t>(a) *
                                                              static_cast<size_t>(a)))
    return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace morphd::models {
namespace {

using AllocTest = morphd::testing::LogCheckedTest;

TEST_F(AllocTest, CounterSeesAllocations) {
  const long before = g_allocs.load();
  auto* v = new std::vector<int>(100);
  delete v;
  EXPECT_GE(g_allocs.load() - before, 2);
}

TEST_F(AllocTest, HotPathDoesNotAllocate) {
  for (bool diffusion : {true, false}) {
    for (int threads : {1, 2}) {
      proto::ModelArchitecture arch;
      arch.set_diffusion(diffusion);
      auto p = Policy::CreateRandom(arch, 3);
      constexpr int kRows = 64;
      Workspace ws(*p, kRows, threads);
      std::vector<obs::PolicyInput> in;
      std::vector<int> rows;
      for (int r = 0; r < kRows; ++r) {
        in.push_back(testing::RandomInput(r, r));
        rows.push_back(r);
      }
      std::array<float, 12> out{};
      auto run = [&] {
        for (int r = 0; r < kRows; ++r) {
          SampleOptions o;
          o.seed = r;
          if (r % 2) o = {SamplerKind::kDdim, 8, 0.5f, static_cast<uint64_t>(r)};
          BeginRow(*p, ws, r, in[r], o);
        }
        StepRows(*p, ws, rows);
        ShortenRow(*p, ws, 0, 3);
        for (int i = 0; i < 60; ++i) StepRows(*p, ws, rows);
        for (int r = 0; r < kRows; ++r) ReadAction(*p, ws, r, out);
        Sample(*p, ws, in[0], SampleOptions{}, out);
      };
      run();  // warm-up
      const long before = g_allocs.load();
      run();
      EXPECT_EQ(g_allocs.load() - before, 0) << "diffusion " << diffusion << " threads " << threads;
    }
  }
}

}  // namespace
}  // namespace morphd::models
