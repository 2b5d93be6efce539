// The network's training-time forward and hand-written backward passes (Eigen), templated on
// the scalar so the gradient checks run in double and training in float. Activations are
// column-major, one sample per column (features x N). Weights are read from a flat parameter
// vector (offsets in a NetShape, models/net_shape.h), row-major [out, in] like the model file.
//
// Written so that a step is its matrix products plus one fused pass per layer:
//   - forward: P = W A (GEMM), then ONE pass that adds the bias and writes both the ELU output
//     A' = max(P+b, 0) + E - 1 and E = exp(min(P+b, 0)), which is also elu'(P+b) (1 above 0,
//     exp below); backward: dP = (W^T dA') .* E, no second exp, no per-sample work;
//   - the GRU's input products for all T steps in one GEMM (forward W_ih [x_0..x_T-1], backward
//     dW_ih = dG [x_0..x_T-1]^T, dW_hh = dGh [h_1..h_T-1]^T); only W_hh h_t and W_hh^T dGh_t
//     stay per step (the recurrence);
//   - gradients are written (not accumulated), so a caller can give every batch chunk its own
//     buffer and sum them in a fixed order (models/trainer.cc: threads).
// This header is compiled once per instruction set (models/train_isa.inc): every name in it
// lives in the inline namespace MORPHD_ISA_NS, and those translation units rename Eigen, so the
// per-ISA copies of these templates never meet at link time.
// Not thread-safe per instance (it keeps its forward caches); allocation: caches grow to the
// largest batch seen, then are reused.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "models/net_shape.h"

#ifndef MORPHD_ISA_NS
#define MORPHD_ISA_NS host
#endif

namespace morphd::models {
inline namespace MORPHD_ISA_NS {

template <typename S>
using Mat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <typename S>
using RowMap = Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
template <typename S>
using ConstRowMap =
    Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
template <typename S>
using VecMap = Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, 1>>;
template <typename S>
using ConstVecMap = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>>;
template <typename S>
using ConstMatMap = Eigen::Map<const Mat<S>>;

// ---- Layers (each with its backward; tests check every one against finite differences) ----

// ELU (alpha 1) and its derivative from the pre-activation (reference forms, tests).
template <typename S>
Mat<S> Elu(const Mat<S>& x) {
  return (x.array() > S(0)).select(x.array(), x.array().exp() - S(1)).matrix();
}
// dX = dY * elu'(X), elu'(x) = 1 (x > 0) or exp(x).
template <typename S>
Mat<S> EluBackward(const Mat<S>& x, const Mat<S>& dy) {
  return (dy.array() * (x.array() > S(0)).select(Mat<S>::Ones(x.rows(), x.cols()).array(),
                                                   x.array().exp()))
      .matrix();
}

// The fused form: with v = P + b (per column), A = max(v, 0) + (E - 1), E = exp(min(v, 0)).
// A equals Elu(v) and E equals elu'(v) exactly (exp(0) = 1), in one pass over P.
template <typename S, typename PMat>
void BiasEluForward(const PMat& P, const S* b, Mat<S>* A, Mat<S>* E) {
  const Eigen::Index n = P.rows();
  A->resize(n, P.cols());
  E->resize(n, P.cols());
  const ConstVecMap<S> bias(b, n);
  for (Eigen::Index j = 0; j < P.cols(); ++j) {
    const auto v = P.col(j).array() + bias.array();
    E->col(j).array() = v.min(S(0)).exp();
    A->col(j).array() = v.max(S(0)) + (E->col(j).array() - S(1));
  }
}

// Y = W X + b. W: out x in (row-major map), b: out, X: in x N.
template <typename S, typename XMat>
void LinearForward(const ConstRowMap<S>& W, const ConstVecMap<S>& b, const XMat& X, Mat<S>* Y) {
  Y->noalias() = W * X;
  Y->colwise() += b;
}
// Writes dW = dY X^T, db = rowsum(dY), and dX = W^T dY when dX is not null.
template <typename S, typename XMat>
void LinearBackward(const ConstRowMap<S>& W, const XMat& X, const Mat<S>& dY, RowMap<S>* dW,
                    VecMap<S>* db, Mat<S>* dX) {
  dW->noalias() = dY * X.transpose();
  *db = dY.rowwise().sum();
  if (dX) dX->noalias() = W.transpose() * dY;
}

// GRU (PyTorch gate order r, z, n) over T steps from h_0 = 0. Every per-step quantity of all
// T steps sits side by side in one matrix (step t in columns t*N .. t*N+N-1).
template <typename S>
struct GruCache {
  int T = 0, N = 0;
  Mat<S> x;                 // D x T*N: the inputs, step by step
  Mat<S> gi;                // 3H x T*N: W_ih x_t + b_ih
  Mat<S> h;                 // H x (T+1)*N: h_0 (= 0) .. h_T
  Mat<S> r, z, n, ghn;      // H x T*N
  Mat<S> gh, dgi, dgh, dh, dprev;  // scratch
};
template <typename S>
struct GruParams {
  ConstRowMap<S> w_ih, w_hh;   // 3H x D, 3H x H
  ConstVecMap<S> b_ih, b_hh;   // 3H
};
template <typename S>
struct GruGrads {
  RowMap<S> w_ih, w_hh;
  VecMap<S> b_ih, b_hh;
};

// Runs the GRU on c->x (filled by the caller: D x T*N) and returns h_T (a block of c->h).
template <typename S>
auto GruForwardCached(const GruParams<S>& p, int T, int N, GruCache<S>* c) {
  const int H = static_cast<int>(p.w_hh.cols());
  c->T = T;
  c->N = N;
  c->gi.noalias() = p.w_ih * c->x;
  c->gi.colwise() += p.b_ih;
  c->h.resize(H, static_cast<Eigen::Index>(T + 1) * N);
  c->h.leftCols(N).setZero();
  c->r.resize(H, static_cast<Eigen::Index>(T) * N);
  c->z.resize(H, c->r.cols());
  c->n.resize(H, c->r.cols());
  c->ghn.resize(H, c->r.cols());
  c->gh.resize(3 * H, N);
  auto sig = [](const auto& a) { return S(1) / (S(1) + (-a).exp()); };
  for (int t = 0; t < T; ++t) {
    const Eigen::Index o = static_cast<Eigen::Index>(t) * N;
    if (t == 0) {
      c->gh = p.b_hh.replicate(1, N);  // W_hh h_0 = 0
    } else {
      c->gh.noalias() = p.w_hh * c->h.middleCols(o, N);
      c->gh.colwise() += p.b_hh;
    }
    const auto gi = c->gi.middleCols(o, N);
    c->r.middleCols(o, N).array() = sig(gi.topRows(H).array() + c->gh.topRows(H).array());
    c->z.middleCols(o, N).array() =
        sig(gi.middleRows(H, H).array() + c->gh.middleRows(H, H).array());
    c->ghn.middleCols(o, N) = c->gh.bottomRows(H);
    c->n.middleCols(o, N).array() =
        (gi.bottomRows(H).array() + c->r.middleCols(o, N).array() * c->gh.bottomRows(H).array())
            .tanh();
    const auto z = c->z.middleCols(o, N).array();
    c->h.middleCols(o + N, N).array() =
        (S(1) - z) * c->n.middleCols(o, N).array() + z * c->h.middleCols(o, N).array();
  }
  return c->h.rightCols(N);
}

// Plain form (tests): xs[t] is D x N.
template <typename S>
Mat<S> GruForward(const GruParams<S>& p, const std::vector<Mat<S>>& xs, GruCache<S>* c) {
  const int T = static_cast<int>(xs.size());
  const int N = static_cast<int>(xs[0].cols());
  c->x.resize(xs[0].rows(), static_cast<Eigen::Index>(T) * N);
  for (int t = 0; t < T; ++t) c->x.middleCols(static_cast<Eigen::Index>(t) * N, N) = xs[t];
  return GruForwardCached(p, T, N, c);
}

// Writes the parameter gradients from dh_T = dL/dh_T (H x N). Backward through time is per
// step only for the recurrence (W_hh^T dGh_t); the weight gradients are one GEMM each.
template <typename S, typename DMat>
void GruBackward(const GruParams<S>& p, GruCache<S>& c, const DMat& dh_T, GruGrads<S>* g) {
  const int H = static_cast<int>(p.w_hh.cols());
  const int N = c.N, T = c.T;
  c.dgi.resize(3 * H, static_cast<Eigen::Index>(T) * N);
  c.dgh.resize(3 * H, c.dgi.cols());
  c.dh = dh_T;
  for (int t = T - 1; t >= 0; --t) {
    const Eigen::Index o = static_cast<Eigen::Index>(t) * N;
    const auto z = c.z.middleCols(o, N).array();
    const auto n = c.n.middleCols(o, N).array();
    const auto r = c.r.middleCols(o, N).array();
    const auto dha = c.dh.array();
    auto dan = c.dgi.block(2 * H, o, H, N);
    auto daz = c.dgi.block(H, o, H, N);
    auto dar = c.dgi.block(0, o, H, N);
    dan.array() = dha * (S(1) - z) * (S(1) - n * n);
    daz.array() = dha * (c.h.middleCols(o, N).array() - n) * z * (S(1) - z);
    dar.array() = dan.array() * c.ghn.middleCols(o, N).array() * r * (S(1) - r);
    c.dgh.block(0, o, 2 * H, N) = c.dgi.block(0, o, 2 * H, N);
    c.dgh.block(2 * H, o, H, N).array() = dan.array() * r;
    if (t > 0) {
      c.dprev = (dha * z).matrix();
      c.dprev.noalias() += p.w_hh.transpose() * c.dgh.middleCols(o, N);
      c.dh.swap(c.dprev);
    }
  }
  g->w_ih.noalias() = c.dgi * c.x.transpose();
  g->b_ih = c.dgi.rowwise().sum();
  if (T > 1) {
    const Eigen::Index m = static_cast<Eigen::Index>(T - 1) * N;
    g->w_hh.noalias() = c.dgh.rightCols(m) * c.h.middleCols(N, m).transpose();  // h_0 = 0
  } else {
    g->w_hh.setZero();
  }
  g->b_hh = c.dgh.rowwise().sum();
}

// ---- The whole network ----

// One training batch in normalised units, as pointers to column-major arrays (one sample per
// column, columns contiguous).
template <typename S>
struct BatchView {
  int n = 0;
  const S* z = nullptr;       // input_dim x n: history (T*D), profile, command, gait
  const S* x = nullptr;       // action_dim x n: noisy action x_k (diffusion only)
  const S* s = nullptr;       // n: timestep fraction k / K (diffusion only)
  const S* target = nullptr;  // action_dim x n: the noise (diffusion) or the action (BC)
};

// The same as matrices (tests).
template <typename S>
struct Batch {
  Mat<S> z, x, s, target;
  BatchView<S> view() const {
    return {static_cast<int>(z.cols()), z.data(), x.size() ? x.data() : nullptr,
            s.size() ? s.data() : nullptr, target.data()};
  }
};

template <typename S>
class Network {
 public:
  explicit Network(const NetShape& shape) : L_(shape) {}

  // Squared error over the batch and the action dimensions, divided by mean_over *
  // action_dim (mean_over = 0: the batch's own size), so that chunks of one batch give
  // losses and gradients that sum to the whole batch's. With grad non-null, writes
  // dLoss/dparams (shape.total values, overwritten).
  S Loss(const S* params, const BatchView<S>& b, S* grad, int mean_over = 0);
  S Loss(const S* params, const Batch<S>& b, S* grad) { return Loss(params, b.view(), grad); }
  // The network output (noise or action), action_dim x N.
  const Mat<S>& output() const { return out_; }

 private:
  ConstRowMap<S> W(const S* p, size_t off, int rows, int cols) const {
    return ConstRowMap<S>(p + off, rows, cols);
  }
  ConstVecMap<S> V(const S* p, size_t off, int n) const { return ConstVecMap<S>(p + off, n); }
  RowMap<S> GW(S* g, size_t off, int rows, int cols) const { return RowMap<S>(g + off, rows, cols); }
  VecMap<S> GV(S* g, size_t off, int n) const { return VecMap<S>(g + off, n); }

  NetShape L_;
  GruCache<S> gru_;
  Mat<S> prof_a_, prof_e_, gait_a_, gait_e_, pre_;
  std::vector<Mat<S>> act_, elu_d_;  // act_[l]: input of layer l; elu_d_[l]: elu' of its output
  Mat<S> out_, d_, dx_;
};

template <typename S>
S Network<S>::Loss(const S* p, const BatchView<S>& b, S* grad, int mean_over) {
  const NetShape& L = L_;
  const int N = b.n;
  const int H = L.hidden, D = L.step_dim, T = L.hist_len;
  const int hd = T * D;
  const ConstMatMap<S> z(b.z, L.input_dim, N);
  // GRU: all steps' inputs side by side.
  gru_.x.resize(D, static_cast<Eigen::Index>(T) * N);
  for (int t = 0; t < T; ++t)
    gru_.x.middleCols(static_cast<Eigen::Index>(t) * N, N) = z.middleRows(t * D, D);
  const GruParams<S> gp{W(p, L.gru_w_ih, 3 * H, D), W(p, L.gru_w_hh, 3 * H, H),
                        V(p, L.gru_b_ih, 3 * H), V(p, L.gru_b_hh, 3 * H)};
  GruForwardCached(gp, T, N, &gru_);
  // Encoders.
  const auto zp = z.middleRows(hd, L.profile_dim);
  const auto zc = z.middleRows(hd + L.profile_dim, L.command_dim);
  const auto zg = z.middleRows(hd + L.profile_dim + L.command_dim, L.gait_dim);
  pre_.noalias() = W(p, L.prof_w, L.profile_embed, L.profile_dim) * zp;
  BiasEluForward<S>(pre_, p + L.prof_b, &prof_a_, &prof_e_);
  pre_.noalias() = W(p, L.gait_w, L.gait_embed, L.gait_dim) * zg;
  BiasEluForward<S>(pre_, p + L.gait_b, &gait_a_, &gait_e_);
  // First-layer input [x, temb, f_hist, f_rob, f_gait, cmd].
  act_.resize(L.layers);
  elu_d_.resize(L.layers);
  Mat<S>& x0 = act_[0];
  x0.resize(L.in0, N);
  if (L.diffusion) {
    x0.topRows(L.action_dim) = ConstMatMap<S>(b.x, L.action_dim, N);
    const ConstMatMap<S> s(b.s, 1, N);
    x0.middleRows(L.t_col(), L.time_embed).noalias() =
        V(p, L.time_w, L.time_embed) * s;
    x0.middleRows(L.t_col(), L.time_embed).colwise() += V(p, L.time_b, L.time_embed);
  }
  int c = L.cond_col();
  x0.middleRows(c, H) = gru_.h.rightCols(N);
  c += H;
  x0.middleRows(c, L.profile_embed) = prof_a_;
  c += L.profile_embed;
  x0.middleRows(c, L.gait_embed) = gait_a_;
  c += L.gait_embed;
  x0.middleRows(c, L.command_dim) = zc;
  // MLP: one GEMM and one fused bias + ELU pass per layer.
  for (int l = 0; l < L.layers; ++l) {
    const int out = L.mlp_out(l), in = L.mlp_in(l);
    if (l + 1 < L.layers) {
      pre_.noalias() = W(p, L.mlp_w[l], out, in) * act_[l];
      BiasEluForward<S>(pre_, p + L.mlp_b[l], &act_[l + 1], &elu_d_[l]);
    } else {
      LinearForward<S>(W(p, L.mlp_w[l], out, in), V(p, L.mlp_b[l], out), act_[l], &out_);
    }
  }
  const ConstMatMap<S> target(b.target, L.action_dim, N);
  d_ = out_ - target;
  const S scale = S(1) / (static_cast<S>(mean_over > 0 ? mean_over : N) * L.action_dim);
  const S loss = d_.squaredNorm() * scale;
  if (!grad) return loss;

  // Backward.
  d_ *= S(2) * scale;
  for (int l = L.layers - 1; l >= 0; --l) {
    const int out = L.mlp_out(l), in = L.mlp_in(l);
    RowMap<S> gw = GW(grad, L.mlp_w[l], out, in);
    VecMap<S> gb = GV(grad, L.mlp_b[l], out);
    LinearBackward<S>(W(p, L.mlp_w[l], out, in), act_[l], d_, &gw, &gb, nullptr);
    if (l > 0) {
      dx_.noalias() = W(p, L.mlp_w[l], out, in).transpose() * d_;
      dx_.array() *= elu_d_[l - 1].array();
      d_.swap(dx_);
    }
  }
  // dLoss / d(first-layer input), only the rows that lead to parameters (temb .. f_gait).
  const int r0 = L.t_col();
  const int r1 = L.cond_col() + H + L.profile_embed + L.gait_embed;
  dx_.noalias() = W(p, L.mlp_w[0], L.mlp_out(0), L.in0).middleCols(r0, r1 - r0).transpose() * d_;
  if (L.diffusion) {
    const ConstMatMap<S> s(b.s, 1, N);
    const auto dt = dx_.topRows(L.time_embed);
    GW(grad, L.time_w, L.time_embed, 1).noalias() = dt * s.transpose();
    GV(grad, L.time_b, L.time_embed) = dt.rowwise().sum();
  }
  c = L.cond_col() - r0;
  const auto dh = dx_.middleRows(c, H);
  c += H;
  {
    prof_a_.array() = dx_.middleRows(c, L.profile_embed).array() * prof_e_.array();
    GW(grad, L.prof_w, L.profile_embed, L.profile_dim).noalias() = prof_a_ * zp.transpose();
    GV(grad, L.prof_b, L.profile_embed) = prof_a_.rowwise().sum();
  }
  c += L.profile_embed;
  {
    gait_a_.array() = dx_.middleRows(c, L.gait_embed).array() * gait_e_.array();
    GW(grad, L.gait_w, L.gait_embed, L.gait_dim).noalias() = gait_a_ * zg.transpose();
    GV(grad, L.gait_b, L.gait_embed) = gait_a_.rowwise().sum();
  }
  GruGrads<S> gg{GW(grad, L.gru_w_ih, 3 * H, D), GW(grad, L.gru_w_hh, 3 * H, H),
                 GV(grad, L.gru_b_ih, 3 * H), GV(grad, L.gru_b_hh, 3 * H)};
  GruBackward(gp, gru_, dh, &gg);
  return loss;
}

}  // inline namespace MORPHD_ISA_NS
}  // namespace morphd::models
