// Every kernel set this CPU runs (models/kernels.h) against the portable one and against the
// double-precision network: the inference layer, ELU, and the training loss and gradient.
// Tolerances (float, different vector widths and summation orders):
//   dense / ELU outputs:       |a - b| <= 1e-5 * (1 + |b|)
//   training loss:             relative 1e-5 to the generic set, 1e-4 to the double network
//   gradient, per tensor:      max |a - b| <= 1e-4 * max |b| + 1e-7
//   half conversion:           exact (every one of the 65536 halves; rounding to nearest even)
//   dense_half:                exact widening; outputs as dense on the rounded weights (1e-5),
//                              and within 2^-11 * sum_k |x_k w_kj| of dense on the fp32 weights
#include "models/kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "models/layout.h"
#include "models/network.h"
#include "models/rng.h"
#include "models/trainer.h"
#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {

using KernelsTest = morphd::testing::LogCheckedTest;

std::vector<float> RandomVec(size_t n, Rng& rng, double scale = 1.0) {
  std::vector<float> v(n);
  for (auto& x : v) x = static_cast<float>(scale * rng.Normal());
  return v;
}

TEST_F(KernelsTest, SelectionAndNames) {
  const auto supported = kernels::Supported();
  ASSERT_FALSE(supported.empty());
  EXPECT_STREQ(supported.back()->name, "generic");  // best first, portable last
  EXPECT_NE(kernels::Find("generic"), nullptr);
  EXPECT_EQ(kernels::Find("sse9"), nullptr);
  // The active set is one this CPU runs, and Describe() names it.
  const kernels::KernelSet& a = kernels::Active();
  EXPECT_EQ(kernels::Find(a.name), &a);
  EXPECT_EQ(kernels::Describe().rfind(a.name, 0), 0u) << kernels::Describe();
  // Every compiled set the CPU runs is found, and the best of them is the default.
  const auto names = kernels::CompiledNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "generic"), names.end());
  for (const std::string& n : names) {
    const kernels::KernelSet* k = kernels::Find(n);
    if (k) {
      EXPECT_NE(std::find(supported.begin(), supported.end(), k), supported.end()) << n;
    }
  }
  if (kernels::Find("avx512")) {
    EXPECT_STREQ(supported.front()->name, "avx512");
  } else if (kernels::Find("avx2")) {
    EXPECT_STREQ(supported.front()->name, "avx2");
  }
  for (const kernels::KernelSet* k : supported) EXPECT_GE(k->vector_floats, 4) << k->name;
#if defined(__x86_64__)
  // On a CPU with AVX-512 a build with the x86 sets tests the avx512 one.
  if (std::find(names.begin(), names.end(), "avx512") != names.end() &&
      __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq")) {
    EXPECT_NE(kernels::Find("avx512"), nullptr);
  }
#endif
}

TEST_F(KernelsTest, DenseAndEluEqualAcrossSets) {
  const kernels::KernelSet& g = *kernels::Find("generic");
  Rng rng(3);
  for (int rows : {1, 2, 5, 6, 13, 64}) {
    for (auto [out, in] : {std::pair{256, 12}, {256, 256}, {12, 256}, {40, 7}}) {
      const int outp = kernels::PaddedOut(out);
      const std::vector<float> w = RandomVec(static_cast<size_t>(out) * in, rng, 0.2);
      std::vector<float> wp(kernels::PackedSize(out, in) + 16);
      float* wpa = wp.data() + (16 - reinterpret_cast<uintptr_t>(wp.data()) / 4 % 16) % 16;
      kernels::PackWeights(w.data(), out, in, in, wpa);
      const std::vector<float> x = RandomVec(static_cast<size_t>(rows) * in, rng);
      const std::vector<float> bias = RandomVec(outp, rng);
      const std::vector<float> add = RandomVec(static_cast<size_t>(rows) * outp, rng);
      std::vector<float> want(static_cast<size_t>(rows) * outp);
      g.dense(x.data(), in, rows, in, wpa, outp, bias.data(), add.data(), outp, want.data(), outp,
              true);
      // The generic set itself against a plain loop.
      for (int r = 0; r < rows; ++r)
        for (int j = 0; j < out; ++j) {
          double acc = bias[j] + add[static_cast<size_t>(r) * outp + j];
          for (int k = 0; k < in; ++k)
            acc += double(x[static_cast<size_t>(r) * in + k]) * w[static_cast<size_t>(j) * in + k];
          const double e = acc > 0 ? acc : std::expm1(acc);
          ASSERT_NEAR(want[static_cast<size_t>(r) * outp + j], e, 1e-4 * (1 + std::abs(e)))
              << rows << " " << out << "x" << in;
        }
      for (const kernels::KernelSet* k : kernels::Supported()) {
        std::vector<float> got(want.size());
        k->dense(x.data(), in, rows, in, wpa, outp, bias.data(), add.data(), outp, got.data(),
                 outp, true);
        for (int r = 0; r < rows; ++r)
          for (int j = 0; j < out; ++j) {
            const size_t i = static_cast<size_t>(r) * outp + j;
            ASSERT_NEAR(got[i], want[i], 1e-5 * (1 + std::abs(want[i])))
                << k->name << " rows " << rows << " " << out << "x" << in;
          }
      }
    }
  }
  std::vector<float> e0 = RandomVec(1000, rng, 3.0);
  std::vector<float> want = e0;
  g.elu_in_place(want.data(), static_cast<int>(want.size()));
  for (const kernels::KernelSet* k : kernels::Supported()) {
    std::vector<float> got = e0;
    k->elu_in_place(got.data(), static_cast<int>(got.size()));
    for (size_t i = 0; i < got.size(); ++i)
      ASSERT_NEAR(got[i], want[i], 1e-6 * (1 + std::abs(want[i]))) << k->name << " " << e0[i];
  }
}

// The GRU gates of every set against the libm formulas, at a width of whole vectors (64, the
// default) and one with a tail (37), with pre-activations up to +-40 (no overflow in exp).
TEST_F(KernelsTest, GruGatesMatchTheLibmFormulasInEverySet) {
  Rng rng(11);
  for (int H : {64, 37}) {
    for (double scale : {2.0, 40.0}) {
      const std::vector<float> gi = RandomVec(3 * H, rng, scale), gh = RandomVec(3 * H, rng, scale);
      const std::vector<float> h0 = RandomVec(H, rng, 1.0);
      std::vector<float> want = h0;
      for (int j = 0; j < H; ++j) {
        const float r = 1.f / (1.f + std::exp(-(gi[j] + gh[j])));
        const float u = 1.f / (1.f + std::exp(-(gi[H + j] + gh[H + j])));
        const float n = std::tanh(gi[2 * H + j] + r * gh[2 * H + j]);
        want[j] = (1.f - u) * n + u * h0[j];
      }
      for (const kernels::KernelSet* k : kernels::Supported()) {
        std::vector<float> got = h0;
        k->gru_gates(gi.data(), gh.data(), got.data(), H);
        for (int j = 0; j < H; ++j)
          ASSERT_NEAR(got[j], want[j], 1e-6) << k->name << " H " << H << " unit " << j;
      }
    }
  }
}

TEST_F(KernelsTest, HalfConversionRoundsToNearestEvenAndWidensExactly) {
  int finite = 0;
  for (uint32_t h = 0; h < 65536; ++h) {
    const float f = kernels::HalfToFloat(static_cast<uint16_t>(h));
    const uint32_t e = (h >> 10) & 31;
    if (e == 31) {
      EXPECT_EQ(std::isnan(f), (h & 0x3ff) != 0) << h;
      continue;
    }
    ++finite;
    ASSERT_EQ(kernels::FloatToHalf(f), h) << h;  // round trip
    // The value itself: (-1)^s 2^(e-15) (1 + m/1024), or 2^-14 m/1024 for e = 0.
    const double m = h & 0x3ff;
    const double mag = e == 0 ? std::ldexp(m / 1024, -14) : std::ldexp(1 + m / 1024, int(e) - 15);
    const double want = (h & 0x8000 ? -1 : 1) * mag;
    ASSERT_EQ(double(f), want) << h;
    // Halfway to the next half up in magnitude: ties to even; a hair above rounds up.
    if ((h & 0x7fff) < 0x7bff) {
      const float next = kernels::HalfToFloat(static_cast<uint16_t>(h + 1));
      const float mid = static_cast<float>((double(f) + double(next)) / 2);  // exact in float
      EXPECT_EQ(kernels::FloatToHalf(mid), (h & 1) ? h + 1 : h) << h;
      EXPECT_EQ(kernels::FloatToHalf(std::nextafter(mid, 2 * next)), h + 1) << h;
      EXPECT_EQ(kernels::FloatToHalf(std::nextafter(mid, 0.f)), h) << h;
    }
  }
  EXPECT_EQ(finite, 2 * 31 * 1024);
  EXPECT_EQ(kernels::FloatToHalf(65504.f), 0x7bff);
  EXPECT_EQ(kernels::FloatToHalf(65519.f), 0x7bff);
  EXPECT_EQ(kernels::FloatToHalf(65520.f), 0x7c00);  // overflow: infinity
  EXPECT_EQ(kernels::FloatToHalf(-1e30f), 0xfc00);
  EXPECT_EQ(kernels::FloatToHalf(1e-9f), 0);         // below half the smallest subnormal
  EXPECT_TRUE(kernels::HalfFits(65519.f));
  EXPECT_FALSE(kernels::HalfFits(65520.f));
  EXPECT_FALSE(kernels::HalfFits(std::nanf("")));
}

// dense_half (the sets with F16C) against dense on the same weights rounded to halves, and
// against the fp32 weights within the rounding's bound.
TEST_F(KernelsTest, DenseHalfEqualsDenseOnHalfRoundedWeights) {
  const kernels::KernelSet& g = *kernels::Find("generic");
  EXPECT_EQ(g.dense_half, nullptr);  // no F16C in the portable set
  int tested = 0;
  for (const kernels::KernelSet* k : kernels::Supported()) {
    if (!k->dense_half) continue;
    ++tested;
    // Widening: a 256 x 256 layer holding every finite half once (NaN and infinities -> 0),
    // multiplied by unit vectors, gives each weight back exactly.
    {
      const int n = 256;
      std::vector<uint16_t> wh(static_cast<size_t>(n) * n);
      std::vector<float> want(wh.size());
      for (size_t i = 0; i < wh.size(); ++i) {
        const uint16_t h = static_cast<uint16_t>(i);
        wh[i] = ((h >> 10) & 31) == 31 ? 0 : h;
        want[i] = kernels::HalfToFloat(wh[i]);
      }
      std::vector<float> x(n, 0.f), y(n);
      for (int kk = 0; kk < n; ++kk) {
        x[kk] = 1.f;
        if (kk > 0) x[kk - 1] = 0.f;
        // Packed layout: panel p, input kk, column c at (p * n + kk) * 16 + c.
        k->dense_half(x.data(), n, 1, n, wh.data(), n, nullptr, nullptr, 0, y.data(), n, false);
        for (int j = 0; j < n; ++j) {
          const size_t at = (static_cast<size_t>(j / kernels::kPanel) * n + kk) * kernels::kPanel +
                            j % kernels::kPanel;
          ASSERT_EQ(y[j], want[at]) << k->name << " input " << kk << " output " << j;
        }
      }
    }
    Rng rng(4);
    for (int rows : {1, 2, 3, 5, 6, 13, 64}) {
      for (auto [out, in] : {std::pair{256, 256}, {256, 12}, {12, 256}, {40, 7}}) {
        const int outp = kernels::PaddedOut(out);
        std::vector<float> w = RandomVec(static_cast<size_t>(out) * in, rng, 0.1);
        w[0] = 3e-6f;  // a subnormal half
        std::vector<float> wr(w.size());
        for (size_t i = 0; i < w.size(); ++i) wr[i] = kernels::HalfRound(w[i]);
        std::vector<float> wp(kernels::PackedSize(out, in) + 16);
        float* wpa = wp.data() + (16 - reinterpret_cast<uintptr_t>(wp.data()) / 4 % 16) % 16;
        kernels::PackWeights(wr.data(), out, in, in, wpa);
        std::vector<uint16_t> wh(kernels::PackedSize(out, in));
        kernels::PackWeightsHalf(w.data(), out, in, in, wh.data());
        const std::vector<float> x = RandomVec(static_cast<size_t>(rows) * in, rng);
        const std::vector<float> bias = RandomVec(outp, rng);
        const std::vector<float> add = RandomVec(static_cast<size_t>(rows) * outp, rng);
        std::vector<float> want(static_cast<size_t>(rows) * outp), got(want.size());
        for (bool elu : {false, true}) {
          g.dense(x.data(), in, rows, in, wpa, outp, bias.data(), add.data(), outp, want.data(),
                  outp, elu);
          k->dense_half(x.data(), in, rows, in, wh.data(), outp, bias.data(), add.data(), outp,
                        got.data(), outp, elu);
          for (int r = 0; r < rows; ++r)
            for (int j = 0; j < out; ++j) {
              const size_t i = static_cast<size_t>(r) * outp + j;
              ASSERT_NEAR(got[i], want[i], 1e-5 * (1 + std::abs(want[i])))
                  << k->name << " rows " << rows << " " << out << "x" << in;
              if (elu) continue;
              // Against the fp32 weights: each product is off by at most 2^-11 |x w|.
              double exact = bias[j] + add[i], bound = 0;
              for (int kk = 0; kk < in; ++kk) {
                const double p = double(x[static_cast<size_t>(r) * in + kk]) *
                                 w[static_cast<size_t>(j) * in + kk];
                exact += p;
                bound += std::abs(p);
              }
              ASSERT_NEAR(got[i], exact, bound / 2048 + 1e-5 * (1 + std::abs(exact)))
                  << k->name << " rows " << rows << " " << out << "x" << in;
            }
        }
      }
    }
  }
  // Every x86 set but the portable one reads halves.
  for (const char* name : {"avx2", "avx512"}) {
    if (const kernels::KernelSet* k = kernels::Find(name)) {
      EXPECT_NE(k->dense_half, nullptr) << name;
    }
  }
  if (kernels::Supported().size() > 1) {
    EXPECT_GT(tested, 0);
  }
}

proto::ModelArchitecture Arch(bool diffusion) {
  proto::ModelArchitecture a;  // the paper's sizes but narrower MLP, to keep the test short
  a.set_diffusion(diffusion);
  a.set_mlp_width(96);
  a.set_mlp_layers(4);
  return a;
}

TEST_F(KernelsTest, TrainingLossAndGradientEqualAcrossSetsAndToDouble) {
  for (bool diffusion : {true, false}) {
    const Layout L = MakeLayout(Arch(diffusion));
    const NetShape shape = MakeNetShape(L);
    std::vector<float> p(L.total);
    InitParams(L, 7, p.data());
    Rng rng(8);
    const int N = 37;  // odd, so no kernel sees only whole vectors
    const std::vector<float> z = RandomVec(static_cast<size_t>(L.input_dim) * N, rng);
    const std::vector<float> x = RandomVec(static_cast<size_t>(L.action_dim) * N, rng);
    const std::vector<float> t = RandomVec(static_cast<size_t>(L.action_dim) * N, rng);
    std::vector<float> s(N);
    for (auto& v : s) v = static_cast<float>(rng.Uniform());
    kernels::TrainBatch b{N, z.data(), diffusion ? x.data() : nullptr,
                          diffusion ? s.data() : nullptr, t.data()};
    // The double network (this test's own translation unit).
    Network<double> dn(shape);
    const std::vector<double> pd(p.begin(), p.end());
    Batch<double> bd;
    bd.z = Eigen::Map<const Mat<float>>(z.data(), L.input_dim, N).cast<double>();
    bd.target = Eigen::Map<const Mat<float>>(t.data(), L.action_dim, N).cast<double>();
    if (diffusion) {
      bd.x = Eigen::Map<const Mat<float>>(x.data(), L.action_dim, N).cast<double>();
      bd.s = Eigen::Map<const Mat<float>>(s.data(), 1, N).cast<double>();
    }
    std::vector<double> gd(L.total);
    const double loss_d = dn.Loss(pd.data(), bd, gd.data());
    std::unique_ptr<kernels::TrainNet> gnet(kernels::Find("generic")->new_train_net(shape));
    std::vector<float> gg(L.total);
    const float loss_g = gnet->Loss(p.data(), b, gg.data(), 0);
    EXPECT_NEAR(loss_g, loss_d, 1e-4 * loss_d);
    auto compare = [&](const auto& got, const auto& want, double tol, const std::string& what) {
      for (const TensorSpec& ts : L.tensors) {
        double wmax = 0, dmax = 0;
        for (size_t i = 0; i < ts.size(); ++i) {
          wmax = std::max(wmax, std::abs(double(want[ts.offset + i])));
          dmax = std::max(dmax, std::abs(double(got[ts.offset + i]) - double(want[ts.offset + i])));
        }
        EXPECT_LE(dmax, tol * wmax + 1e-7) << what << " " << ts.name;
      }
    };
    compare(gg, gd, 1e-3, "generic vs double");
    for (const kernels::KernelSet* k : kernels::Supported()) {
      std::unique_ptr<kernels::TrainNet> net(k->new_train_net(shape));
      std::vector<float> g(L.total, std::nanf(""));  // every entry must be written
      const float loss = net->Loss(p.data(), b, g.data(), 0);
      EXPECT_NEAR(loss, loss_g, 1e-5 * loss_g) << k->name;
      compare(g, gg, 1e-4, std::string(k->name) + (diffusion ? " ddpm" : " bc"));
      // Chunks with mean_over = N sum to the whole batch's loss and gradient.
      std::vector<float> g1(L.total), g2(L.total);
      const int n1 = 20;
      kernels::TrainBatch b1 = b, b2 = b;
      b1.n = n1;
      b2.n = N - n1;
      b2.z += static_cast<size_t>(n1) * L.input_dim;
      b2.target += static_cast<size_t>(n1) * L.action_dim;
      if (diffusion) b2.x += static_cast<size_t>(n1) * L.action_dim, b2.s += n1;
      const float l12 = net->Loss(p.data(), b1, g1.data(), N) + net->Loss(p.data(), b2, g2.data(), N);
      EXPECT_NEAR(l12, loss, 1e-5 * loss) << k->name;
      for (size_t i = 0; i < g.size(); ++i) g1[i] += g2[i];
      compare(g1, g, 1e-4, std::string(k->name) + " chunked");
    }
  }
}

TEST_F(KernelsTest, TrainingIsIndependentOfThreadsAndEqualAcrossSets) {
  proto::ModelArchitecture a = Arch(true);
  proto::TrainConfig c;
  c.set_batch(600);  // three chunks, the last one short
  c.set_steps(3);
  c.set_log_every(0);
  const TrainData data = SyntheticData(1200, 4, false);
  Trainer t1(a, {}, c, data);
  t1.SetThreads(1);
  t1.Run();
  Trainer t3(a, {}, c, data);
  t3.SetThreads(3);
  t3.Run();
  EXPECT_EQ(t1.params(), t3.params());  // bit-exact
  for (const kernels::KernelSet* k : kernels::Supported()) {
    Trainer tk(a, {}, c, data);
    tk.SetKernels(*k);
    const double l0 = tk.Step();
    Trainer tg(a, {}, c, data);
    tg.SetKernels(*kernels::Find("generic"));
    EXPECT_NEAR(l0, tg.Step(), 1e-5 * l0) << k->name;
    EXPECT_EQ(&tk.kernel_set(), k);
  }
}

}  // namespace
}  // namespace morphd::models
