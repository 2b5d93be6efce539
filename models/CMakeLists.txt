# The policy: network, diffusion sampler, trainer, behaviour-cloning baseline, model files.
# May use Eigen and proto/ only.
#
# Instruction set. MORPHD_NATIVE=ON compiles models/ (and whatever links it) for the build
# machine (-march=native: fastest, not portable). Otherwise MORPHD_AVX2=ON (default) targets
# x86-64 with AVX2 + FMA (Haswell, 2013, and later; every Intel NUC and server CPU in service):
# the kernels run about 2x faster than the SSE2 baseline, and the binary still runs on any
# such machine. MORPHD_AVX2=OFF gives plain x86-64 (SSE2). The flags are PUBLIC so that every
# translation unit that instantiates Eigen with models/ types agrees on vector width and
# alignment (mixing them would break Eigen's ODR and alignment assumptions).
option(MORPHD_NATIVE "Compile models/ with -march=native (fast, not portable)" OFF)
option(MORPHD_AVX2 "Compile models/ for x86-64 with AVX2 and FMA (when MORPHD_NATIVE is OFF)" ON)
set(MORPHD_MODELS_ARCH_FLAGS "")
if(MORPHD_NATIVE)
  set(MORPHD_MODELS_ARCH_FLAGS -march=native)
elseif(MORPHD_AVX2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(MORPHD_MODELS_ARCH_FLAGS -mavx2 -mfma)
endif()

morphd_library(models
  SOURCES policy.cc kernels.cc schedule.cc layout.cc model_file.cc
  DEPS morphd::proto Eigen3::Eigen Threads::Threads
)
target_compile_options(morphd_models PUBLIC ${MORPHD_MODELS_ARCH_FLAGS})
# The kernels are written as a*b + c; let the compiler fuse them into FMA instructions.
set_source_files_properties(kernels.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=fast")

# The trainer (hand-written backprop, Adam, EMA, checkpoints). Server and clients never link it.
morphd_library(trainer
  SOURCES trainer.cc
  DEPS morphd::models
)
# Element-wise optimiser loops must round the same in their vector and scalar iterations.
set_source_files_properties(trainer.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")

# The CLI verbs (`morphd train`, `morphd bench policy`).
morphd_library(models_cli
  SOURCES cli.cc bench.cc
  DEPS morphd::trainer morphd::dataset
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::models_cli)
