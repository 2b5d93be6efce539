// The network's training-time forward and hand-written backward passes (Eigen), templated on
// the scalar so the gradient checks run in double and training in float. Activations are
// column-major, one sample per column (features x N). Weights are read from a flat parameter
// vector through the Layout (models/layout.h), row-major [out, in] like the model file.
// Not thread-safe per instance (it keeps its forward caches); allocation: caches grow to the
// largest batch seen, then are reused.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "models/layout.h"

namespace morphd::models {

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

// ---- Layers (each with its backward; tests check every one against finite differences) ----

// ELU (alpha 1) and its derivative from the pre-activation.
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

// Y = W X + b. W: out x in (row-major map), b: out, X: in x N.
template <typename S>
void LinearForward(const ConstRowMap<S>& W, const ConstVecMap<S>& b, const Mat<S>& X, Mat<S>* Y) {
  Y->noalias() = W * X;
  Y->colwise() += b;
}
// Accumulates dW += dY X^T, db += rowsum(dY); writes dX = W^T dY when dX is not null.
template <typename S>
void LinearBackward(const ConstRowMap<S>& W, const Mat<S>& X, const Mat<S>& dY, RowMap<S>* dW,
                    VecMap<S>* db, Mat<S>* dX) {
  dW->noalias() += dY * X.transpose();
  *db += dY.rowwise().sum();
  if (dX) dX->noalias() = W.transpose() * dY;
}

// GRU (PyTorch gate order r, z, n) over T steps from h_0 = 0.
template <typename S>
struct GruCache {
  std::vector<Mat<S>> x, h, r, z, n, ghn;  // x[t]: D x N; h[t]: H x N (h[0] = 0), ...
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

template <typename S>
Mat<S> GruForward(const GruParams<S>& p, const std::vector<Mat<S>>& xs, GruCache<S>* c) {
  const int H = static_cast<int>(p.w_hh.cols());
  const int N = static_cast<int>(xs[0].cols());
  const int T = static_cast<int>(xs.size());
  c->x = xs;
  c->h.assign(T + 1, Mat<S>::Zero(H, N));
  c->r.resize(T);
  c->z.resize(T);
  c->n.resize(T);
  c->ghn.resize(T);
  Mat<S> gi, gh;
  for (int t = 0; t < T; ++t) {
    gi.noalias() = p.w_ih * xs[t];
    gi.colwise() += p.b_ih;
    gh.noalias() = p.w_hh * c->h[t];
    gh.colwise() += p.b_hh;
    auto sig = [](const auto& a) { return (S(1) / (S(1) + (-a).exp())).matrix(); };
    c->r[t] = sig(gi.topRows(H).array() + gh.topRows(H).array());
    c->z[t] = sig(gi.middleRows(H, H).array() + gh.middleRows(H, H).array());
    c->ghn[t] = gh.bottomRows(H);
    c->n[t] = (gi.bottomRows(H).array() + c->r[t].array() * c->ghn[t].array()).tanh().matrix();
    c->h[t + 1] = ((S(1) - c->z[t].array()) * c->n[t].array() +
                   c->z[t].array() * c->h[t].array()).matrix();
  }
  return c->h[T];
}

// Accumulates the parameter gradients from dh = dL/dh_T (H x N).
template <typename S>
void GruBackward(const GruParams<S>& p, const GruCache<S>& c, Mat<S> dh, GruGrads<S>* g) {
  const int H = static_cast<int>(p.w_hh.cols());
  const int N = static_cast<int>(dh.cols());
  const int T = static_cast<int>(c.x.size());
  Mat<S> dgi(3 * H, N), dgh(3 * H, N);
  for (int t = T - 1; t >= 0; --t) {
    const auto z = c.z[t].array();
    const auto n = c.n[t].array();
    const auto r = c.r[t].array();
    const auto dha = dh.array();
    const Mat<S> dan = (dha * (S(1) - z) * (S(1) - n * n)).matrix();
    const Mat<S> daz = (dha * (c.h[t].array() - n) * z * (S(1) - z)).matrix();
    const Mat<S> dar = (dan.array() * c.ghn[t].array() * r * (S(1) - r)).matrix();
    dgi.topRows(H) = dar;
    dgi.middleRows(H, H) = daz;
    dgi.bottomRows(H) = dan;
    dgh.topRows(H) = dar;
    dgh.middleRows(H, H) = daz;
    dgh.bottomRows(H) = (dan.array() * r).matrix();
    g->w_ih.noalias() += dgi * c.x[t].transpose();
    g->b_ih += dgi.rowwise().sum();
    g->w_hh.noalias() += dgh * c.h[t].transpose();
    g->b_hh += dgh.rowwise().sum();
    Mat<S> dprev = (dha * z).matrix();
    dprev.noalias() += p.w_hh.transpose() * dgh;
    dh = std::move(dprev);
  }
}

// ---- The whole network ----

// One training batch in normalised units.
template <typename S>
struct Batch {
  Mat<S> z;       // input_dim x N: history (T*D), profile, command, gait
  Mat<S> x;       // action_dim x N: noisy action x_k (diffusion only)
  Mat<S> s;       // 1 x N: timestep fraction k / K (diffusion only)
  Mat<S> target;  // action_dim x N: the noise (diffusion) or the action (BC)
};

template <typename S>
class Network {
 public:
  explicit Network(const Layout& layout) : L_(layout) {}

  // Mean squared error over the batch and the action dimensions. With grad non-null,
  // writes dLoss/dparams (layout.total values, overwritten).
  S Loss(const S* params, const Batch<S>& b, S* grad);
  // The network output (noise or action), action_dim x N.
  const Mat<S>& output() const { return out_; }

 private:
  ConstRowMap<S> W(const S* p, int idx) const {
    const auto& t = L_.tensors[idx];
    return ConstRowMap<S>(p + t.offset, t.rows, t.cols);
  }
  ConstVecMap<S> V(const S* p, int idx) const {
    return ConstVecMap<S>(p + L_.tensors[idx].offset, L_.tensors[idx].rows);
  }
  RowMap<S> GW(S* g, int idx) const {
    const auto& t = L_.tensors[idx];
    return RowMap<S>(g + t.offset, t.rows, t.cols);
  }
  VecMap<S> GV(S* g, int idx) const {
    return VecMap<S>(g + L_.tensors[idx].offset, L_.tensors[idx].rows);
  }

  const Layout& L_;
  GruCache<S> gru_;
  Mat<S> prof_pre_, gait_pre_;
  std::vector<Mat<S>> act_, pre_;  // act_[l]: input of layer l; pre_[l]: its pre-activation
  Mat<S> out_;
};

template <typename S>
S Network<S>::Loss(const S* p, const Batch<S>& b, S* grad) {
  const Layout& L = L_;
  const int N = static_cast<int>(b.z.cols());
  const int hd = L.hist_len * L.step_dim;
  // Encoders.
  std::vector<Mat<S>> xs(L.hist_len);
  for (int t = 0; t < L.hist_len; ++t) xs[t] = b.z.middleRows(t * L.step_dim, L.step_dim);
  const GruParams<S> gp{W(p, L.gru_w_ih), W(p, L.gru_w_hh), V(p, L.gru_b_ih), V(p, L.gru_b_hh)};
  const Mat<S> h = GruForward(gp, xs, &gru_);
  LinearForward<S>(W(p, L.prof_w), V(p, L.prof_b), b.z.middleRows(hd, L.profile_dim), &prof_pre_);
  LinearForward<S>(W(p, L.gait_w), V(p, L.gait_b),
                   b.z.middleRows(hd + L.profile_dim + L.command_dim, L.gait_dim), &gait_pre_);
  // First-layer input [x, temb, f_hist, f_rob, f_gait, cmd].
  act_.resize(L.layers);
  pre_.resize(L.layers);
  Mat<S>& x0 = act_[0];
  x0.resize(L.in0, N);
  if (L.diffusion) {
    x0.topRows(L.action_dim) = b.x;
    Mat<S> temb;
    LinearForward<S>(W(p, L.time_w), V(p, L.time_b), b.s, &temb);
    x0.middleRows(L.t_col(), L.time_embed) = temb;
  }
  int c = L.cond_col();
  x0.middleRows(c, L.hidden) = h;
  c += L.hidden;
  x0.middleRows(c, L.profile_embed) = Elu<S>(prof_pre_);
  c += L.profile_embed;
  x0.middleRows(c, L.gait_embed) = Elu<S>(gait_pre_);
  c += L.gait_embed;
  x0.middleRows(c, L.command_dim) = b.z.middleRows(hd + L.profile_dim, L.command_dim);
  // MLP.
  for (int l = 0; l < L.layers; ++l) {
    LinearForward<S>(W(p, L.mlp_w[l]), V(p, L.mlp_b[l]), act_[l], &pre_[l]);
    if (l + 1 < L.layers) act_[l + 1] = Elu<S>(pre_[l]);
  }
  out_ = pre_[L.layers - 1];
  const Mat<S> diff = out_ - b.target;
  const S scale = S(1) / (static_cast<S>(N) * L.action_dim);
  const S loss = diff.squaredNorm() * scale;
  if (!grad) return loss;

  // Backward.
  std::fill(grad, grad + L.total, S(0));
  Mat<S> d = diff * (S(2) * scale);
  Mat<S> dx;
  for (int l = L.layers - 1; l >= 0; --l) {
    RowMap<S> gw = GW(grad, L.mlp_w[l]);
    VecMap<S> gb = GV(grad, L.mlp_b[l]);
    LinearBackward<S>(W(p, L.mlp_w[l]), act_[l], d, &gw, &gb, &dx);
    if (l > 0) d = EluBackward<S>(pre_[l - 1], dx);
  }
  // dx = dLoss / d(first-layer input).
  if (L.diffusion) {
    RowMap<S> gw = GW(grad, L.time_w);
    VecMap<S> gb = GV(grad, L.time_b);
    const Mat<S> dt = dx.middleRows(L.t_col(), L.time_embed);
    LinearBackward<S>(W(p, L.time_w), b.s, dt, &gw, &gb, nullptr);
  }
  c = L.cond_col();
  const Mat<S> dh = dx.middleRows(c, L.hidden);
  c += L.hidden;
  {
    const Mat<S> dpre = EluBackward<S>(prof_pre_, dx.middleRows(c, L.profile_embed));
    RowMap<S> gw = GW(grad, L.prof_w);
    VecMap<S> gb = GV(grad, L.prof_b);
    LinearBackward<S>(W(p, L.prof_w), b.z.middleRows(hd, L.profile_dim), dpre, &gw, &gb, nullptr);
  }
  c += L.profile_embed;
  {
    const Mat<S> dpre = EluBackward<S>(gait_pre_, dx.middleRows(c, L.gait_embed));
    RowMap<S> gw = GW(grad, L.gait_w);
    VecMap<S> gb = GV(grad, L.gait_b);
    LinearBackward<S>(W(p, L.gait_w), b.z.middleRows(hd + L.profile_dim + L.command_dim, L.gait_dim),
                      dpre, &gw, &gb, nullptr);
  }
  GruGrads<S> gg{GW(grad, L.gru_w_ih), GW(grad, L.gru_w_hh), GV(grad, L.gru_b_ih),
                 GV(grad, L.gru_b_hh)};
  GruBackward(gp, gru_, dh, &gg);
  return loss;
}

}  // namespace morphd::models
