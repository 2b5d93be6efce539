// The avx2 kernel set (models/kernels.h), compiled with -mavx2 -mfma (Haswell and later).
#define MORPHD_ISA_NS avx2
#include "models/kernels_isa.inc"
