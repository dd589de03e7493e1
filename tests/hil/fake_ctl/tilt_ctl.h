/*
 * Fake controller for the HIL tests (test scaffolding, not a control law). Implements
 * firmware_c/tilt_ctl_api.h with float32 arithmetic (+ - * only) that depends on every input and on
 * its own history, so any bit lost on the link, any re-run of a step or any contraction to FMA shows
 * up in the outputs. The real controller drops in through GEN_DIR. Its own tilt_ctl.c and tilt_ctl.h
 * take the place of firmware_c's (a controller folder's file wins over the runtime's of the same name).
 */
#ifndef TILT_CTL_H_INCLUDED
#define TILT_CTL_H_INCLUDED

#include "tilt_ctl_api.h"

#if TILT_RUNTIME_ABI != 3
#error "tests/hil/fake_ctl implements TILT_RUNTIME_ABI 3 of tilt_ctl_api.h"
#endif

#ifdef __cplusplus
extern "C" {
#endif

struct tilt_ctl_s {
    tilt_traj_t traj;
    float dt;
    float acc[4];     /* an integrator, so every step depends on all earlier ones */
    uint32_t steps;   /* steps run since init/reset */
};

/* sizeof(tilt_ctl_t), for callers that only see the API header (the ctypes SIL). */
size_t tilt_ctl_sizeof(void);

#ifdef __cplusplus
}
#endif
#endif /* TILT_CTL_H_INCLUDED */
