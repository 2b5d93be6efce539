// The generic kernel set (models/kernels.h), compiled with no ISA flags: the portable baseline of the target (SSE2 on x86-64).
#define MORPHD_ISA_NS generic
#include "models/kernels_isa.inc"
