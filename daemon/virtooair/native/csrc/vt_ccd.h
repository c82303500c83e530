/* CCD on an SMPL chain (ik/ccd.py) — shared by ccd.c and upper.c.
 *
 * A chain's constants come from Python (native/upper.py builds them from ik/chain.py and
 * ik/ccd.py), so every number is defined once, in Python.  The struct layout is mirrored
 * by ``native.upper.CHAIN`` (a numpy dtype with align=True); ``vt_ccd_chain_size``
 * lets the loader check the two agree.
 */
#ifndef VT_CCD_H
#define VT_CCD_H

#include <stdint.h>
#include "vt_scalar.h"

#define VT_CCD_MAX_K 3      /* longest chain: collar, shoulder, elbow */

typedef struct {
    int32_t k;                       /* rotating joints */
    int32_t hinge;                   /* chain position of the (one) hinge, -1: none */
    int32_t joints[VT_CCD_MAX_K];    /* SMPL indices of the joints (for the solver's record) */
    int32_t end;                     /* SMPL index of the end effector */
    double root_offset[3];           /* chain.root_offset */
    double offsets[VT_CCD_MAX_K][3]; /* chain.offsets */
    double axis[3];                  /* unit hinge axis (scalar_chain's) */
    double max_flex;                 /* chain.ELBOW_MAX_FLEX */
    double collar_weight;            /* ccd.COLLAR_WEIGHT */
    double collar_max_turn;          /* ccd.COLLAR_MAX_TURN */
    double reach_margin;             /* ccd._REACH_MARGIN */
    double exact;                    /* ccd._EXACT */
} vt_chain;

/* Result bits of vt_ccd_run (low 16 bits: iterations). */
#define VT_CCD_REACHABLE 0x10000
#define VT_CCD_CONVERGED 0x20000
#define VT_CCD_BAD_TARGET (-1)

/* ccd.solve on structs: local[] in/out (k quaternions), returns iterations | bits. */
int vt_ccd_run(const vt_chain *c, vt_vec bp, vt_quat br, vt_quat *local, vt_vec t, double tol, int max_iter,
               double *residual);

/* chain.forward_scalar: pos[k+1], rot[k]. */
void vt_ccd_forward(const vt_chain *c, vt_vec bp, vt_quat br, const vt_quat *local, vt_vec *pos, vt_quat *rot);

/* Python's min(a, b) / max(a, b) for two floats: the first argument unless the second is
 * strictly smaller / larger (so NaN and signed zeros come out as in the reference). */
static inline double vt_py_min(double a, double b) { return b < a ? b : a; }
static inline double vt_py_max(double a, double b) { return b > a ? b : a; }

#endif
