// Finite-difference gradient checks of every layer and of the whole loss, in double.
#include "models/network.h"

#include <gtest/gtest.h>

#include "models/layout.h"
#include "models/rng.h"
#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {

using NetworkTest = morphd::testing::LogCheckedTest;
using M = Mat<double>;

// Tolerances for every check, kept in one place: central differences with step kH.
constexpr double kH = 1e-6;
constexpr double kRelTol = 1e-6;
constexpr double kAbsTol = 1e-8;

void ExpectClose(double analytic, double numeric, const std::string& what) {
  EXPECT_NEAR(analytic, numeric, kAbsTol + kRelTol * std::max(std::abs(analytic), std::abs(numeric)))
      << what;
}

M Random(int r, int c, Rng& rng, double scale = 1.0) {
  M m(r, c);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = scale * rng.Normal();
  return m;
}

// Central difference of f with respect to every entry of `v`.
template <typename F>
void CheckAll(double* v, size_t n, const double* analytic, F f, const std::string& what) {
  for (size_t i = 0; i < n; ++i) {
    const double keep = v[i];
    v[i] = keep + kH;
    const double up = f();
    v[i] = keep - kH;
    const double down = f();
    v[i] = keep;
    ExpectClose(analytic[i], (up - down) / (2 * kH), what + "[" + std::to_string(i) + "]");
  }
}

TEST_F(NetworkTest, EluGradient) {
  Rng rng(1);
  M x = Random(5, 4, rng), r = Random(5, 4, rng);
  const M dx = EluBackward<double>(x, r);
  CheckAll(x.data(), x.size(), dx.data(), [&] { return (Elu<double>(x).array() * r.array()).sum(); },
           "elu");
  EXPECT_DOUBLE_EQ(Elu<double>(M::Constant(1, 1, -1.0))(0), std::expm1(-1.0));
  EXPECT_DOUBLE_EQ(Elu<double>(M::Constant(1, 1, 2.0))(0), 2.0);
}

TEST_F(NetworkTest, LinearGradient) {
  Rng rng(2);
  std::vector<double> w(6 * 4), b(6);
  for (auto& v : w) v = rng.Normal();
  for (auto& v : b) v = rng.Normal();
  M x = Random(4, 3, rng), r = Random(6, 3, rng);
  auto loss = [&] {
    M y;
    LinearForward<double>(ConstRowMap<double>(w.data(), 6, 4), ConstVecMap<double>(b.data(), 6), x, &y);
    return (y.array() * r.array()).sum();
  };
  std::vector<double> gw(w.size(), 0.0), gb(b.size(), 0.0);
  RowMap<double> mgw(gw.data(), 6, 4);
  VecMap<double> mgb(gb.data(), 6);
  M dx;
  LinearBackward<double>(ConstRowMap<double>(w.data(), 6, 4), x, r, &mgw, &mgb, &dx);
  CheckAll(w.data(), w.size(), gw.data(), loss, "W");
  CheckAll(b.data(), b.size(), gb.data(), loss, "b");
  CheckAll(x.data(), x.size(), dx.data(), loss, "X");
}

TEST_F(NetworkTest, GruGradient) {
  Rng rng(3);
  const int D = 5, H = 4, N = 3, T = 4;
  std::vector<double> wih(3 * H * D), whh(3 * H * H), bih(3 * H), bhh(3 * H);
  for (auto* v : {&wih, &whh, &bih, &bhh})
    for (auto& x : *v) x = 0.7 * rng.Normal();
  std::vector<M> xs;
  for (int t = 0; t < T; ++t) xs.push_back(Random(D, N, rng));
  const M r = Random(H, N, rng);
  auto params = [&] {
    return GruParams<double>{ConstRowMap<double>(wih.data(), 3 * H, D),
                             ConstRowMap<double>(whh.data(), 3 * H, H),
                             ConstVecMap<double>(bih.data(), 3 * H),
                             ConstVecMap<double>(bhh.data(), 3 * H)};
  };
  auto loss = [&] {
    GruCache<double> c;
    return (GruForward(params(), xs, &c).array() * r.array()).sum();
  };
  std::vector<double> g1(wih.size(), 0.0), g2(whh.size(), 0.0), g3(bih.size(), 0.0),
      g4(bhh.size(), 0.0);
  GruGrads<double> g{RowMap<double>(g1.data(), 3 * H, D), RowMap<double>(g2.data(), 3 * H, H),
                     VecMap<double>(g3.data(), 3 * H), VecMap<double>(g4.data(), 3 * H)};
  GruCache<double> c;
  GruForward(params(), xs, &c);
  GruBackward(params(), c, r, &g);
  CheckAll(wih.data(), wih.size(), g1.data(), loss, "w_ih");
  CheckAll(whh.data(), whh.size(), g2.data(), loss, "w_hh");
  CheckAll(bih.data(), bih.size(), g3.data(), loss, "b_ih");
  CheckAll(bhh.data(), bhh.size(), g4.data(), loss, "b_hh");
}

proto::ModelArchitecture SmallArch(bool diffusion) {
  proto::ModelArchitecture a;
  a.set_diffusion(diffusion);
  a.set_gru_hidden(6);
  a.set_profile_embed(4);
  a.set_gait_embed(3);
  a.set_time_embed(4);
  a.set_mlp_width(16);
  a.set_mlp_layers(3);
  return a;
}

TEST_F(NetworkTest, WholeLossGradient) {
  for (bool diffusion : {true, false}) {
    const Layout L = MakeLayout(SmallArch(diffusion));
    std::vector<float> pf(L.total);
    InitParams(L, 4, pf.data());
    std::vector<double> p(pf.begin(), pf.end());
    Rng rng(5);
    const int N = 3;
    Batch<double> b;
    b.z = Random(L.input_dim, N, rng);
    b.target = Random(L.action_dim, N, rng);
    if (diffusion) {
      b.x = Random(L.action_dim, N, rng);
      b.s = M(1, N);
      b.s << 0.1, 0.5, 0.9;
    }
    Network<double> net(MakeNetShape(L));
    std::vector<double> grad(L.total);
    const double loss0 = net.Loss(p.data(), b, grad.data());
    EXPECT_GT(loss0, 0);
    CheckAll(p.data(), p.size(), grad.data(), [&] { return net.Loss(p.data(), b, nullptr); },
             diffusion ? "ddpm loss" : "bc loss");
    // Every tensor receives some gradient.
    for (const auto& t : L.tensors) {
      double sum = 0;
      for (size_t i = 0; i < t.size(); ++i) sum += std::abs(grad[t.offset + i]);
      EXPECT_GT(sum, 0) << t.name;
    }
  }
}

}  // namespace
}  // namespace morphd::models
