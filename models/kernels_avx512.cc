// The avx512 kernel set (models/kernels.h), compiled with -mavx512f -mavx512vl -mavx512bw
// -mavx512dq -mavx2 -mfma (Skylake-SP, Zen 4 and later).
#define MORPHD_ISA_NS avx512
#include "models/kernels_isa.inc"
