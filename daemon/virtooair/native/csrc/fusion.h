/* Shared by the fusion*.c files: SMPL's joints, the learned lower body's input layout, the
 * constants Python passes in (vt_fusion_params, vt_ground_params), the grounding state, and
 * the small torso helpers of fusion/pelvis.py that compose, the inputs and the frame all use.
 *
 * Every function in the fusion*.c files mirrors a Python function (named in each file's
 * header) line for line, in the same operation order, so that built with -ffp-contract=off
 * both give the same doubles (tests/native/test_fusion_native.py holds them to 1e-6).
 *
 *   spine_chain / spine3_world / split_spine      fusion/pelvis.py spine_chain, spine3_world, split_spine
 *   row_normalize                                 core/quat.py normalize (the array path, one row)
 */
#ifndef VT_FUSION_H
#define VT_FUSION_H

#include <stdint.h>
#include <string.h>

#include "vt_scalar.h"

/* SMPL joints (core/smpl.py J) */
enum { PELVIS = 0, L_HIP = 1, R_HIP = 2, SPINE1 = 3, L_KNEE = 4, R_KNEE = 5, SPINE2 = 6, L_ANKLE = 7,
       R_ANKLE = 8, SPINE3 = 9, L_FOOT = 10, R_FOOT = 11, HEAD = 15, L_WRIST = 20, R_WRIST = 21, NJ = 24 };

/* lower_body/features.py */
#define WINDOW 8
#define N_LEG 8
#define CAMERA_FEATURES (2 + N_LEG + 6 * N_LEG)
#define CAMERA_OFFSET (WINDOW * 15 + 6)
#define N_INPUTS (CAMERA_OFFSET + CAMERA_FEATURES + 4 * N_LEG)
#define N_QUATS (1 + N_LEG)
#define N_OUTPUTS (4 * N_QUATS + 1 + 2)   /* quaternions, root height, (left, right) contact */

/* The joint indices and feature layout above are the structure of SMPL and of the model's
 * input; the bindings compare them with the Python modules' (vt_fusion_layout) before any use.
 * protocol/v1.py JointSource and Flag values come in vt_fusion_params (src_*, flag_*). */

/* Everything constant for one fuser; filled by native/fusion.py from the Python modules. */
typedef struct {
    double off[NJ][3];           /* smpl.DEFAULT_OFFSETS: spine chain (fusion.pelvis), devices (live) */
    double hmd_pos[3], hmd_rot[4], ctrl_pos[2][3];   /* core.rig head -> headset, wrists -> controllers */
    double window_floor_y;       /* live.Window.floor_y (= the fuser's floor) */
    double max_age_s;            /* features.MAX_AGE_S */
    double base_min_conf;        /* features.BASE_MIN_CONFIDENCE */
    double pelvis_tilt, smooth_s, camera_weight;   /* LearnedLegs */
    double blend_s;              /* LossBlend.blend_s */
    double learned_conf;         /* lower_body.LEARNED_CONFIDENCE */
    int64_t step_ns;             /* live.Window.step_ns */
    int32_t with_camera;
    int32_t learned_contact;     /* the model's contact head drives the grounding (LearnedLegs.contacts) */
    int32_t src_gt, src_camera, src_fallback, src_tracker, src_learned;
    int64_t flag_gt, flag_person, flag_camera_ok, flag_legs_fallback, flag_grounded, flag_degraded;
    double head_min_m;           /* features.HEAD_MIN_M */
} vt_fusion_params;

/* fusion/grounding.py Grounding's constants (ContactParams) */
typedef struct {
    double off[NJ][3];
    double ankle_h, toe_h;
    double speed_tau_s, speed_lo, speed_hi, height_lo, height_hi, enter_p, exit_p, leash, blend_s, snap_height,
        pivot_rad, exit_speed_lo, exit_speed_hi, leash_camera, replant_w, drift_leash;
} vt_ground_params;

/* One foot of GroundingState (fusion/grounding.py _Foot), as doubles. */
typedef struct {
    double planted, w, lock[3], has_sole, sole[4], has_smooth, smooth_xz[2], speed, p, has_last, last_t, stepping;
} vt_foot;

static inline vt_vec off_of(const double off[NJ][3], int j) { return vt_v(off[j]); }

/* ---- fusion/pelvis.py ------------------------------------------------------------- */

/* spine_chain: the root -> spine3 vector and spine3's global rotation */
static inline vt_vec spine_chain(const vt_fusion_params *P, vt_quat pelvis, vt_quat s1, vt_quat s2, vt_quat s3,
                                 vt_quat *rot) {
    vt_quat g1 = vt_mul(pelvis, s1);
    vt_quat g2 = vt_mul(g1, s2);
    vt_vec v = vt_add(vt_add(vt_rotate(pelvis, off_of(P->off, SPINE1)), vt_rotate(g1, off_of(P->off, SPINE2))),
                      vt_rotate(g2, off_of(P->off, SPINE3)));
    *rot = vt_mul(g2, s3);
    return v;
}

/* spine3_world */
static inline vt_vec spine3_world(const vt_fusion_params *P, vt_vec root, vt_quat pelvis, vt_quat s1,
                                  vt_quat s2, vt_quat s3, vt_quat *rot) {
    return vt_add(root, spine_chain(P, pelvis, s1, s2, s3, rot));
}

/* split_spine */
static inline void split_spine(vt_quat pelvis, vt_quat spine3, vt_quat out[3]) {
    vt_quat rel = vt_mul(vt_conj(pelvis), spine3);
    vt_quat third = vt_slerp_from_identity(rel, 1.0 / 3.0);
    out[0] = third;
    out[1] = third;
    out[2] = vt_mul(vt_conj(vt_mul(third, third)), rel);
}

/* core.quat.normalize / canonical of one row of an array, as the array path computes them */
static inline vt_quat row_normalize(vt_quat q) {
    double n = sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    if (n < VT_EPS) return VT_IDENTITY;
    return vt_quat4(q.x / n, q.y / n, q.z / n, q.w / n);
}

static inline vt_quat qf(const float *p) { return vt_quat4(p[0], p[1], p[2], p[3]); }
static inline void store_f32_canonical(float *p, vt_quat q) {
    q = vt_canonical(q);
    p[0] = (float)q.x; p[1] = (float)q.y; p[2] = (float)q.z; p[3] = (float)q.w;
}

/* Grounding.__call__ on 24 local rotations in place (fusion_ground.c); the planted bits. */
int vt_fusion_ground_quats(const vt_ground_params *G, vt_vec root, vt_quat *quats, double t, vt_foot feet[2],
                           const double *contact, int camera);

#endif
