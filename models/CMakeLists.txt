# The policy: network, diffusion sampler, trainer, behaviour-cloning baseline, model files.
# May use Eigen and proto/ only.
#
# Instruction set: one binary for every x86-64 CPU. The compute kernels (inference and
# training, models/kernels.h) are compiled three times, each copy in its own translation unit
# with its own flags (kernels_generic.cc: none, kernels_avx2.cc: AVX2+FMA+F16C, kernels_avx512.cc:
# AVX-512 F/VL/BW/DQ); models/kernels.cc picks one at start-up from CPUID (MORPHD_KERNEL
# forces one). The flags are PRIVATE to those three files: every other file of the program,
# models/ included, is compiled for the plain target, so no Eigen or standard-library code
# compiled for a wider ISA can be shared with it (kernels_isa.inc renames Eigen there).
# MORPHD_X86_KERNELS=OFF (or a non-x86 target) builds the portable set only.
set(MORPHD_X86_KERNELS_DEFAULT OFF)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(MORPHD_X86_KERNELS_DEFAULT ON)
endif()
option(MORPHD_X86_KERNELS "Compile the AVX2 and AVX-512 kernel sets (x86-64 only)"
       ${MORPHD_X86_KERNELS_DEFAULT})
set(MORPHD_KERNEL_SOURCES kernels_generic.cc)
if(MORPHD_X86_KERNELS)
  list(APPEND MORPHD_KERNEL_SOURCES kernels_avx2.cc kernels_avx512.cc)
  set_source_files_properties(kernels_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma;-mf16c")
  set_source_files_properties(kernels_avx512.cc PROPERTIES COMPILE_OPTIONS
    "-mavx512f;-mavx512vl;-mavx512bw;-mavx512dq;-mavx2;-mfma;-Wno-maybe-uninitialized")
endif()
# The kernels are written as a*b + c; let the compiler fuse them into FMA instructions.
set_property(SOURCE ${MORPHD_KERNEL_SOURCES} APPEND PROPERTY COMPILE_OPTIONS "-ffp-contract=fast")

morphd_library(models
  SOURCES policy.cc workspace.cc thread_pool.cc kernels.cc ${MORPHD_KERNEL_SOURCES} schedule.cc layout.cc model_file.cc
  DEPS morphd::proto Eigen3::Eigen Threads::Threads
)
if(MORPHD_X86_KERNELS)
  set_source_files_properties(kernels.cc PROPERTIES COMPILE_DEFINITIONS "MORPHD_X86_KERNELS=1")
endif()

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

# The libtorch peer benchmark (models/torch_peer.cc): optional, OFF by default, and only
# where Debian's libtorch-dev is installed (it is not in morphd.sh's packages; CI never
# builds it). `cmake -DMORPHD_TORCH_PEER=ON` then `build/bin/morphd_torch_peer --json out.json`.
option(MORPHD_TORCH_PEER "Build the libtorch peer benchmark (needs libtorch-dev)" OFF)
if(MORPHD_TORCH_PEER)
  find_package(Torch QUIET)
  if(Torch_FOUND)
    add_executable(morphd_torch_peer torch_peer.cc)
    target_link_libraries(morphd_torch_peer PRIVATE morphd::trainer ${TORCH_LIBRARIES})
  else()
    message(WARNING "MORPHD_TORCH_PEER=ON but libtorch (TorchConfig.cmake) was not found: "
                    "apt-get install libtorch-dev; the peer benchmark is not built")
  endif()
endif()
