#include "models/layout.h"

#include <cmath>
#include <string>

#include "models/model_file.h"
#include "models/rng.h"
#include "proto/observation.h"

namespace morphd::models {

std::string ValidateArchitecture(const proto::ModelArchitecture& a) {
  auto bad = [](const char* field, int v, const char* want) {
    return std::string("architecture.") + field + " must be " + want + ", got " +
           std::to_string(v);
  };
  if (a.layout_version() != obs::kLayoutVersion)
    return "architecture.layout_version " + std::to_string(a.layout_version()) +
           " does not match this build's observation layout v" +
           std::to_string(obs::kLayoutVersion);
  if (a.history_length() != obs::kHistoryLength)
    return bad("history_length", a.history_length(), "4 (proto/observation.h)");
  if (a.step_dim() != obs::kStepDim)
    return bad("step_dim", a.step_dim(), std::to_string(obs::kStepDim).c_str());
  if (a.profile_dim() != obs::kProfileDim) return bad("profile_dim", a.profile_dim(), "9");
  if (a.gait_dim() != obs::kGaitDim) return bad("gait_dim", a.gait_dim(), "3");
  if (a.command_dim() != obs::kCommandDim) return bad("command_dim", a.command_dim(), "3");
  if (a.action_dim() != obs::kActionDim) return bad("action_dim", a.action_dim(), "12");
  if (a.gru_hidden() < 1 || a.gru_hidden() > 1024) return bad("gru_hidden", a.gru_hidden(), "1..1024");
  if (a.profile_embed() < 1 || a.profile_embed() > 1024)
    return bad("profile_embed", a.profile_embed(), "1..1024");
  if (a.gait_embed() < 1 || a.gait_embed() > 1024) return bad("gait_embed", a.gait_embed(), "1..1024");
  if (a.diffusion() && (a.time_embed() < 1 || a.time_embed() > 1024))
    return bad("time_embed", a.time_embed(), "1..1024");
  if (a.mlp_layers() < 2 || a.mlp_layers() > 32) return bad("mlp_layers", a.mlp_layers(), "2..32");
  if (a.mlp_width() < 16 || a.mlp_width() > 4096 || a.mlp_width() % 16 != 0)
    return bad("mlp_width", a.mlp_width(), "a multiple of 16 in 16..4096");
  return "";
}

int64_t Layout::step_macs() const {
  int64_t m = 0;
  for (int l = 0; l < layers; ++l) m += int64_t{l == 0 ? (diffusion ? action_dim : 0) : width} * mlp_out(l);
  if (!diffusion) m += int64_t{cond_dim} * width;  // BC: the one step is the whole network
  return m;
}

int64_t Layout::begin_macs() const {
  return int64_t{hist_len} * 3 * hidden * (step_dim + hidden) + profile_embed * profile_dim +
         gait_embed * gait_dim + int64_t{cond_dim} * width;
}

proto::ModelArchitecture StampLayout(proto::ModelArchitecture arch) {
  // Unset: this build's layout (the proto defaults are layout 2's).
  if (!arch.has_layout_version()) arch.set_layout_version(obs::kLayoutVersion);
  if (!arch.has_step_dim()) arch.set_step_dim(obs::kStepDim);
  return arch;
}

Layout MakeLayout(const proto::ModelArchitecture& arch) {
  // An architecture made in code leaves the layout fields unset: this build's (a file's are
  // always written: ValidateModelFile).
  const proto::ModelArchitecture a = StampLayout(arch);
  if (std::string err = ValidateArchitecture(a); !err.empty()) throw ModelFileError(err);
  Layout L;
  L.diffusion = a.diffusion();
  L.hist_len = a.history_length();
  L.step_dim = a.step_dim();
  L.hidden = a.gru_hidden();
  L.profile_dim = a.profile_dim();
  L.profile_embed = a.profile_embed();
  L.gait_dim = a.gait_dim();
  L.gait_embed = a.gait_embed();
  L.command_dim = a.command_dim();
  L.time_embed = a.diffusion() ? a.time_embed() : 0;
  L.action_dim = a.action_dim();
  L.width = a.mlp_width();
  L.layers = a.mlp_layers();
  L.cond_dim = L.hidden + L.profile_embed + L.gait_embed + L.command_dim;
  L.in0 = (L.diffusion ? L.action_dim + L.time_embed : 0) + L.cond_dim;
  L.input_dim = L.hist_len * L.step_dim + L.profile_dim + L.command_dim + L.gait_dim;
  auto add = [&](const std::string& name, int rows, int cols) {
    TensorSpec t{name, rows, cols, L.total};
    L.total += t.size();
    L.tensors.push_back(t);
    return static_cast<int>(L.tensors.size()) - 1;
  };
  const int H = L.hidden;
  L.gru_w_ih = add("gru.w_ih", 3 * H, L.step_dim);
  L.gru_w_hh = add("gru.w_hh", 3 * H, H);
  L.gru_b_ih = add("gru.b_ih", 3 * H, 0);
  L.gru_b_hh = add("gru.b_hh", 3 * H, 0);
  L.prof_w = add("profile.weight", L.profile_embed, L.profile_dim);
  L.prof_b = add("profile.bias", L.profile_embed, 0);
  L.gait_w = add("gait.weight", L.gait_embed, L.gait_dim);
  L.gait_b = add("gait.bias", L.gait_embed, 0);
  if (L.diffusion) {
    L.time_w = add("time.weight", L.time_embed, 1);
    L.time_b = add("time.bias", L.time_embed, 0);
  }
  for (int l = 0; l < L.layers; ++l) {
    L.mlp_w.push_back(add("mlp." + std::to_string(l) + ".weight", L.mlp_out(l), L.mlp_in(l)));
    L.mlp_b.push_back(add("mlp." + std::to_string(l) + ".bias", L.mlp_out(l), 0));
  }
  return L;
}

void InitParams(const Layout& L, uint64_t seed, float* params) {
  Rng rng(seed ^ 0x6d6f727068646c6full);
  auto fill = [&](int idx, double bound) {
    const TensorSpec& t = L.tensors[idx];
    for (size_t i = 0; i < t.size(); ++i)
      params[t.offset + i] = static_cast<float>((2.0 * rng.Uniform() - 1.0) * bound);
  };
  const double g = 1.0 / std::sqrt(static_cast<double>(L.hidden));
  for (int idx : {L.gru_w_ih, L.gru_w_hh, L.gru_b_ih, L.gru_b_hh}) fill(idx, g);
  fill(L.prof_w, 1.0 / std::sqrt(double(L.profile_dim)));
  fill(L.prof_b, 1.0 / std::sqrt(double(L.profile_dim)));
  fill(L.gait_w, 1.0 / std::sqrt(double(L.gait_dim)));
  fill(L.gait_b, 1.0 / std::sqrt(double(L.gait_dim)));
  if (L.diffusion) {
    fill(L.time_w, 1.0);
    fill(L.time_b, 1.0);
  }
  for (int l = 0; l < L.layers; ++l) {
    const double b = 1.0 / std::sqrt(static_cast<double>(L.mlp_in(l)));
    fill(L.mlp_w[l], b);
    fill(L.mlp_b[l], b);
  }
}

NetShape MakeNetShape(const Layout& L) {
  NetShape s;
  s.diffusion = L.diffusion;
  s.hist_len = L.hist_len;
  s.step_dim = L.step_dim;
  s.hidden = L.hidden;
  s.profile_dim = L.profile_dim;
  s.profile_embed = L.profile_embed;
  s.gait_dim = L.gait_dim;
  s.gait_embed = L.gait_embed;
  s.command_dim = L.command_dim;
  s.time_embed = L.time_embed;
  s.action_dim = L.action_dim;
  s.width = L.width;
  s.layers = L.layers;
  s.in0 = L.in0;
  s.input_dim = L.input_dim;
  s.total = L.total;
  s.gru_w_ih = L.tensors[L.gru_w_ih].offset;
  s.gru_w_hh = L.tensors[L.gru_w_hh].offset;
  s.gru_b_ih = L.tensors[L.gru_b_ih].offset;
  s.gru_b_hh = L.tensors[L.gru_b_hh].offset;
  s.prof_w = L.tensors[L.prof_w].offset;
  s.prof_b = L.tensors[L.prof_b].offset;
  s.gait_w = L.tensors[L.gait_w].offset;
  s.gait_b = L.tensors[L.gait_b].offset;
  if (L.diffusion) {
    s.time_w = L.tensors[L.time_w].offset;
    s.time_b = L.tensors[L.time_b].offset;
  }
  if (L.layers > NetShape::kMaxLayers) throw ModelFileError("mlp_layers above NetShape::kMaxLayers");
  for (int l = 0; l < L.layers; ++l) {
    s.mlp_w[l] = L.tensors[L.mlp_w[l]].offset;
    s.mlp_b[l] = L.tensors[L.mlp_b[l]].offset;
  }
  return s;
}

}  // namespace morphd::models
