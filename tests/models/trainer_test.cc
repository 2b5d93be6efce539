#include "models/trainer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "models/model_file.h"
#include "models/policy.h"
#include "tests/models/test_inputs.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

namespace morphd::models {
namespace {

using ::testing::HasSubstr;
using TrainerTest = morphd::testing::LogCheckedTest;

TEST_F(TrainerTest, AdamMatchesHandComputedSteps) {
  // lr 0.1, betas 0.9 / 0.999, eps 1e-8, gradients 0.5, -1, 0.25 on p0 = 1 (worked by hand:
  // m1 = 0.05, v1 = 0.00025, p1 = 1 - 0.1 * 0.5 / (0.5 + 1e-8); ...).
  float p = 1.f, m = 0.f, v = 0.f;
  const float g[3] = {0.5f, -1.f, 0.25f};
  const double want_p[3] = {0.900000002, 0.9366103542405654, 0.9502794203389762};
  const double want_m[3] = {0.05, -0.055, -0.0245};
  const double want_v[3] = {0.00025, 0.00124975, 0.00131100025};
  for (int t = 1; t <= 3; ++t) {
    AdamStep(0.1, 0.9, 0.999, 1e-8, t, &p, &g[t - 1], &m, &v, 1);
    EXPECT_NEAR(p, want_p[t - 1], 2e-7) << t;
    EXPECT_NEAR(m, want_m[t - 1], 1e-8) << t;
    EXPECT_NEAR(v, want_v[t - 1], 1e-10) << t;
  }
}

TEST_F(TrainerTest, EmaDecaySchedule) {
  EXPECT_DOUBLE_EQ(EmaDecay(0, 0.9999), 0.0);
  EXPECT_NEAR(EmaDecay(99, 0.9999), 1 - std::pow(100.0, -0.75), 1e-15);
  EXPECT_DOUBLE_EQ(EmaDecay(100000000, 0.9999), 0.9999);
}

proto::ModelArchitecture Tiny(bool diffusion) {
  proto::ModelArchitecture a;
  a.set_diffusion(diffusion);
  a.set_gru_hidden(16);
  a.set_mlp_width(64);
  a.set_mlp_layers(4);
  return a;
}

proto::TrainConfig Quick(int steps) {
  proto::TrainConfig c;
  c.set_batch(128);
  c.set_steps(steps);
  c.set_log_every(0);
  c.set_seed(9);
  return c;
}

TEST_F(TrainerTest, RepeatableAndResumesBitExactly) {
  const TrainData data = SyntheticData(600, 1, false);
  Trainer a(Tiny(true), {}, Quick(8), data);
  a.Run();
  Trainer b(Tiny(true), {}, Quick(8), data);
  b.Run();
  EXPECT_EQ(a.params(), b.params());
  // 4 steps, checkpoint, a fresh trainer resumes and runs 4 more.
  const std::string path = morphd::testing::TempPath("morphd_resume.ckpt");
  Trainer c(Tiny(true), {}, Quick(8), data);
  c.Run(4);
  EXPECT_EQ(c.step(), 4);
  c.SaveCheckpoint(path);
  Trainer d(Tiny(true), {}, Quick(8), data);
  d.Resume(path);
  EXPECT_EQ(d.step(), 4);
  d.Run();
  EXPECT_EQ(d.step(), 8);
  EXPECT_EQ(d.params(), a.params());
  EXPECT_EQ(EncodeModelFile([&] { auto f = d.Export(); f.mutable_provenance()->clear_created_unix(); return f; }()),
            EncodeModelFile([&] { auto f = a.Export(); f.mutable_provenance()->clear_created_unix(); return f; }()));
  // Resuming on other data is refused, naming the digests.
  Trainer e(Tiny(true), {}, Quick(8), SyntheticData(600, 2, false));
  try {
    e.Resume(path);
    FAIL();
  } catch (const ModelFileError& err) {
    EXPECT_THAT(err.what(), HasSubstr("checkpoint was trained on dataset"));
  }
  std::filesystem::remove(path);
}

TEST_F(TrainerTest, WarmStartTakesTheModelsWeightsAndNormalisationAndResumesWithThem) {
  const TrainData data = SyntheticData(600, 1, false);
  proto::TrainConfig raw = Quick(60);
  raw.set_ema(false);  // the file gets the trained weights, not a 60-step EMA still near init
  Trainer a(Tiny(true), {}, raw, data);
  a.Run();
  const proto::ModelFile f = a.Export();
  // On the same data: the same split, weights and normalisation, so the same validation loss,
  // and well below a fresh start's.
  Trainer b(Tiny(true), {}, Quick(20), data);
  const double fresh = b.ValidationLoss(true);
  b.WarmStart(f);
  EXPECT_NEAR(b.ValidationLoss(true), f.provenance().val_loss(), 1e-6 * f.provenance().val_loss());
  EXPECT_LT(b.ValidationLoss(true), 0.8 * fresh) << fresh;
  EXPECT_EQ(b.step(), 0);
  // On other data the model's normalisation is kept (not refitted), through a checkpoint too.
  const TrainData other = SyntheticData(600, 2, false);
  const std::string path = morphd::testing::TempPath("morphd_warm.ckpt");
  Trainer c(Tiny(true), {}, Quick(8), other);
  c.WarmStart(f);
  c.Run(4);
  c.SaveCheckpoint(path);
  Trainer d(Tiny(true), {}, Quick(8), other);
  d.Resume(path);
  c.Run();
  d.Run();
  EXPECT_EQ(d.params(), c.params());
  const proto::ModelFile g = d.Export();
  ASSERT_EQ(g.normalization().input_mean_size(), f.normalization().input_mean_size());
  for (int i = 0; i < f.normalization().input_mean_size(); ++i) {
    EXPECT_EQ(g.normalization().input_mean(i), f.normalization().input_mean(i)) << i;
    EXPECT_EQ(g.normalization().input_std(i), f.normalization().input_std(i)) << i;
  }
  Trainer refit(Tiny(true), {}, Quick(8), other);
  EXPECT_NE(refit.Export().normalization().input_mean(0), f.normalization().input_mean(0));
  std::filesystem::remove(path);
  // What does not match is refused, by name.
  auto refused = [&](Trainer& t, const char* what) {
    try {
      t.WarmStart(f);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const ModelFileError& e) {
      EXPECT_THAT(e.what(), HasSubstr(what));
    }
  };
  Trainer bc(Tiny(false), {}, Quick(8), data);
  refused(bc, "architecture");
  proto::ModelArchitecture wide = Tiny(true);
  wide.set_mlp_width(32);
  Trainer narrow(wide, {}, Quick(8), data);
  refused(narrow, "architecture");
  proto::DiffusionSchedule x0;
  x0.set_prediction(proto::DiffusionSchedule::SAMPLE);
  Trainer sample(Tiny(true), x0, Quick(8), data);
  refused(sample, "predicts");
  Trainer stepped(Tiny(true), {}, Quick(8), data);
  stepped.Step();
  refused(stepped, "before the first step");
}

TEST_F(TrainerTest, LossFallsAndProgressIsLogged) {
  auto cfg = Quick(60);
  cfg.set_log_every(30);
  Trainer t(Tiny(false), {}, cfg, SyntheticData(1000, 3, false));
  const double before = t.ValidationLoss(false);
  t.Run();
  EXPECT_LT(t.ValidationLoss(false), 0.6 * before);
  EXPECT_TRUE(Logged("samples/s"));
  EXPECT_TRUE(Logged("ETA"));
  const proto::ModelFile f = t.Export();
  EXPECT_EQ(f.provenance().train_steps(), 60);
  EXPECT_EQ(f.provenance().dataset_samples(), t.train_size());
  EXPECT_EQ(f.provenance().dataset_digest().size(), 16u);
  EXPECT_TRUE(ValidateModelFile(f).empty()) << ValidateModelFile(f);
}

TEST_F(TrainerTest, RefusesBadData) {
  TrainData d;
  d.inputs.resize(10, 5);
  d.actions.resize(12, 5);
  EXPECT_THROW(Trainer(Tiny(true), {}, Quick(1), d), std::invalid_argument);
  TrainData e = SyntheticData(10, 1, false);
  e.actions(0, 3) = std::nanf("");
  EXPECT_THROW(Trainer(Tiny(true), {}, Quick(1), e), std::invalid_argument);
}

// Two separated modes for the same condition: action = +-(0.5 + 0.3 vx) on every joint.
// DDPM must put samples in both modes and few between; BC must land between them. Run for a
// noise-predicting (the paper) and an x0-predicting (schedule.prediction SAMPLE) denoiser.
class TrainerModesTest : public TrainerTest,
                         public ::testing::WithParamInterface<proto::DiffusionSchedule::Prediction> {};

TEST_P(TrainerModesTest, DiffusionKeepsBothModesBehaviourCloningAverages) {
  TrainData data;
  Rng rng(11);
  auto mode_scale = [](float vx) { return 0.5f + 0.3f * vx; };
  for (int j = 0; j < 4000; ++j) {
    obs::PolicyInput in = testing::RandomInput(j, j % 3);
    in.history.fill(0.f);
    in.command = {static_cast<float>(rng.Uniform()), 0.f, 0.f};
    const float sign = rng.Uniform() < 0.5 ? -1.f : 1.f;
    std::array<float, 12> a;
    for (auto& v : a) v = sign * mode_scale(in.command[0]) + static_cast<float>(0.03 * rng.Normal());
    data.Add(in, a);
  }
  auto cfg = Quick(1000);  // batch 128, lr 1e-3: a few seconds
  cfg.set_val_fraction(0);
  proto::DiffusionSchedule schedule;
  schedule.set_prediction(GetParam());
  Trainer ddpm(Tiny(true), schedule, cfg, data);
  ddpm.Run();
  cfg.set_steps(400);
  Trainer bc(Tiny(false), {}, cfg, data);
  bc.Run();
  auto pd = Policy::FromModelFile(ddpm.Export());
  auto pb = Policy::FromModelFile(bc.Export());
  Workspace ws(*pd, 1), wb(*pb, 1);
  // Projection of a sample on the + mode: about +1 or -1 in a mode, about 0 between.
  int plus = 0, minus = 0, between = 0, bc_between = 0, n = 0, n_bc = 0;
  for (int c = 0; c < 10; ++c) {
    obs::PolicyInput in = testing::RandomInput(100000 + c, c % 3);
    in.history.fill(0.f);
    in.command = {0.1f * c, 0.f, 0.f};
    const float m = mode_scale(in.command[0]);
    auto proj = [&](const std::array<float, 12>& a) {
      double s = 0;
      for (float v : a) s += v;
      return s / (12 * m);
    };
    for (int k = 0; k < 40; ++k) {
      std::array<float, 12> a;
      SampleOptions o;
      o.seed = 1000 * c + k;
      ASSERT_TRUE(Sample(*pd, ws, in, o, a));
      const double p = proj(a);
      (p > 0.5 ? plus : p < -0.5 ? minus : between)++;
      ++n;
    }
    std::array<float, 12> a;
    ASSERT_TRUE(Sample(*pb, wb, in, SampleOptions{}, a));
    if (std::abs(proj(a)) < 0.3) ++bc_between;
    ++n_bc;
  }
  // Thresholds: each mode holds >= 25 % of the DDPM samples, <= 10 % fall between (|proj| <=
  // 0.5); >= 90 % of BC actions sit near the mean (|proj| < 0.3).
  EXPECT_GE(plus, n / 4) << plus << " / " << minus << " / " << between;
  EXPECT_GE(minus, n / 4) << plus << " / " << minus << " / " << between;
  EXPECT_LE(between, n / 10) << plus << " / " << minus << " / " << between;
  EXPECT_GE(bc_between, 9 * n_bc / 10);
}

INSTANTIATE_TEST_SUITE_P(Predictions, TrainerModesTest,
                         ::testing::Values(proto::DiffusionSchedule::EPSILON,
                                           proto::DiffusionSchedule::SAMPLE),
                         [](const auto& info) {
                           return proto::DiffusionSchedule::Prediction_Name(info.param);
                         });

}  // namespace
}  // namespace morphd::models
